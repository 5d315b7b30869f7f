"""One sweep run, executed where a worker is (a local process or a Ray task).

:func:`execute_run` plans one scene with the run's settings and returns everything the
sweep keeps: the record for ``results.jsonl`` and the plan document. It writes nothing
itself, so a run on a Ray node without the sweep's folder loses nothing, and the sweep
writes each result in one place. A run that raises is returned as a record with
``status = "error"`` and the error, never lost and never a dead sweep.

A local worker process (:func:`start_local_worker`) ignores SIGINT, so the sweep alone
decides how its workers end (it terminates them on SIGINT or SIGTERM), and it ends
with its parent, even a parent killed by SIGKILL (:func:`end_with_parent`).
"""

from __future__ import annotations

import ctypes
import datetime
import os
import platform
import signal
import sys
import threading
import time
import traceback
from typing import Any

import numpy as np

TRACE_POINTS = 200
"""The first segment's best-energy trace is kept at this many iterations at most."""


def worker_environment(devices: int = 1) -> dict[str, str]:
    """Environment of a worker process: ``devices`` XLA CPU devices (the sweep runs its
    parallelism over workers, not devices) and the parent's compilation cache."""
    env = {"XLA_FLAGS": f"--xla_force_host_platform_device_count={devices}"}
    if "RECONFIG_CACHE_DIR" in os.environ:
        env["RECONFIG_CACHE_DIR"] = os.environ["RECONFIG_CACHE_DIR"]
    return env


def configure_worker(env: dict[str, str]) -> None:
    """Apply ``env`` before JAX starts its backend (a process pool's initializer)."""
    os.environ.update(env)
    from reconfig.app.runtime import enable_compilation_cache

    enable_compilation_cache()


def start_local_worker(env: dict[str, str], parent_pid: int) -> None:
    """A local worker process's initializer (``parent_pid``: the sweep's process): SIGINT
    ignored (a Ctrl-C reaches the whole process group; the sweep then ends its workers
    itself), the process tied to its parent (:func:`end_with_parent`), ``env`` applied."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    end_with_parent(parent_pid)
    configure_worker(env)


PR_SET_PDEATHSIG = 1
"""Linux ``prctl`` option: the signal this process gets when its parent thread ends."""
PARENT_POLL_S = 1.0
"""Where ``prctl`` is missing, how often a watchdog thread checks the parent (seconds)."""


def end_with_parent(parent_pid: int) -> str:
    """End this process when the process ``parent_pid`` (its parent) ends, however it
    ends: on Linux the kernel sends SIGKILL then (``prctl(PR_SET_PDEATHSIG)``; it fires
    when the parent *thread* that started this process ends, which for the sweep's
    workers is the thread running the sweep); elsewhere a daemon thread checks
    ``os.getppid()`` every :data:`PARENT_POLL_S` s. Returns which: ``"prctl"`` or
    ``"watchdog"``. A parent already gone ends this process at once."""
    how = "watchdog"
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            if libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0:
                how = "prctl"
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent_pid:  # the parent died before the kernel was told
        os._exit(1)
    if how == "watchdog":
        threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True).start()
    return how


def _watch_parent(parent_pid: int) -> None:
    while os.getppid() == parent_pid:
        time.sleep(PARENT_POLL_S)
    os._exit(1)


def execute_run(spec: dict[str, Any]) -> dict[str, Any]:
    """Plan ``spec`` (a :class:`reconfig.sweeps.sweep_file.RunSpec` as a dict, plus ``run``,
    its id). Returns ``{"record": ..., "plan": document or None}``."""
    t0 = time.perf_counter()
    base = {
        "run": spec["run"],
        "scene": spec["scene_name"],
        "scene_sha256": spec["scene_sha256"],
        "method": spec["method"],
        "settings": spec["settings"],
        "seed": spec["seed"],
        "worker": {"host": platform.node(), "pid": os.getpid()},
    }
    try:
        record, plan = _plan(spec)
    except Exception as error:  # recorded, not lost: the sweep goes on
        record = {
            "status": "error",
            "message": f"{type(error).__name__}: {error}",
            "traceback": traceback.format_exc(limit=8),
        }
        plan = None
    record = {**base, **record, "wall_s": time.perf_counter() - t0}
    record["finished_at"] = datetime.datetime.now(datetime.timezone.utc).isoformat(
        timespec="seconds"
    )
    return {"record": record, "plan": plan}


def _plan(spec: dict[str, Any]) -> tuple[dict[str, Any], dict]:
    import reconfig  # noqa: F401  (float64 on the host)
    from reconfig.config.loading import load_scene, override_settings
    from reconfig.errors import ReconfigError
    from reconfig.pipeline import plan
    from reconfig.verify import verify_plan

    scene = load_scene(spec["scene_path"])
    if scene.sha256 != spec["scene_sha256"]:
        raise ReconfigError(
            f"scene file {spec['scene_path']!r} changed since the sweep started "
            "(its sha256 differs); start the sweep again"
        )
    scene = override_settings(scene, {**spec["settings"], "annealer.seed": spec["seed"]})
    import jax

    result = plan(scene)
    # Every plan is re-checked from its document and scene alone, as `reconfig verify`
    # would: a solved plan that fails a check is a planner bug, and the report says so.
    verified = verify_plan(result.document, scene)
    stats = result.document["stats"]
    energies = [a.result.energy for a in result.attempts]
    return (
        {
            "status": result.status,
            "message": result.message,
            "verified": verified.ok,
            "verify_failures": [c.name for c in verified.failures],
            "steps": len(result.document["steps"]),
            "segments": stats["segments"],
            "attempts": len(result.attempts),
            "replans": stats["replans"],
            "astar_expansions": stats["astar_expansions"],
            "final_energy": _final_energy(result),
            "energies": energies,
            "iterations": int(sum(a.result.traces.shape[0] for a in result.attempts)),
            "chains": scene.annealer.chains,
            "nonfinite_proposals": stats["nonfinite_proposals"],
            "first_segment": _first_segment_trace(result),
            "timings": {k: float(v) for k, v in result.timings.items()},
            "devices": len(jax.devices()),
        },
        result.document,
    )


def _final_energy(result) -> float | None:
    """The plan's worst segment: the highest float64 energy among its accepted attempts,
    or a failed plan's failing (last) attempt's energy."""
    if not result.attempts:
        return None
    if not result.solved:
        return float(result.attempts[-1].result.energy)
    return float(max(a.result.energy for a in result.attempts if a.accepted))


def _first_segment_trace(result) -> dict[str, list] | None:
    """The first attempt's best energy so far against iteration (every seed and method
    of a scene plans the same first segment), at most ``TRACE_POINTS`` points."""
    if not result.attempts:
        return None
    traces = np.asarray(result.attempts[0].result.traces, np.float64)
    best = np.minimum.accumulate(np.min(np.where(np.isfinite(traces), traces, np.inf), axis=1))
    index = np.unique(np.linspace(0, len(best) - 1, min(TRACE_POINTS, len(best))).astype(int))
    return {"iterations": (index + 1).tolist(), "best_energy": best[index].tolist()}
