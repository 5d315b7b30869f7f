"""``reconfig sweep``: run every plan of a sweep file, in parallel, resumably.

Runs execute in local worker processes (``concurrent.futures`` with the ``spawn``
start method, one XLA CPU device each) or as tasks on a Ray cluster; nothing here
schedules work by hand. The sweep's process is the only writer of its folder:

- ``scenes/<name>-<sha8>.toml``: a copy of every scene, which the plans name;
- ``runs/<run id>/plan.json``: each run's plan (FORMATS.md), written atomically;
- ``results.jsonl``: one record per finished run, appended after its plan is written
  (``reconfig.sweeps.results``).

A sweep started again over the same folder skips every run recorded there, so a killed
sweep resumes where it stopped and loses no finished run.

SIGINT or SIGTERM sent to the sweep's process (alone, or to its whole process group)
stops it cleanly (:class:`StopSignals`): no run is started after it, runs already
finished are recorded, the worker processes are terminated (SIGTERM, then SIGKILL after
:data:`WORKER_GRACE_S`) and waited for, or the Ray tasks cancelled, and
:attr:`SweepSummary.stop_signal` says which signal it was (the command exits with
128 + its number: 130 for SIGINT, 143 for SIGTERM). Local workers also end with the
sweep's process when it is killed outright (``reconfig.sweeps.worker.end_with_parent``).
"""

from __future__ import annotations

import multiprocessing
import os
import shutil
import signal
import sys
import threading
import time
from collections.abc import Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from tqdm import tqdm

from reconfig.errors import ReconfigError
from reconfig.io.atomic_files import atomic_path
from reconfig.io.plan_file import write_plan
from reconfig.sweeps.results import ResultsFile, read_results
from reconfig.sweeps.sweep_file import RunSpec, Sweep
from reconfig.sweeps.worker import (
    configure_worker,
    execute_run,
    start_local_worker,
    worker_environment,
)

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
"""The signals that stop a sweep cleanly (see the module's docstring)."""
POLL_S = 0.2
"""How often the sweep looks for a stop signal while it waits for its runs (seconds)."""
WORKER_GRACE_S = 3.0
"""How long terminated worker processes get to exit before they are killed (seconds)."""


@dataclass
class SweepSummary:
    total: int
    finished_before: int
    ran: int = 0
    statuses: dict[str, int] = field(default_factory=dict)
    interrupted: str = ""
    """Why the sweep stopped before its last run ("" when it did not)."""
    stop_signal: int = 0
    """The signal that stopped the sweep (``signal.SIGINT`` or ``SIGTERM``), else 0."""
    seconds: float = 0.0

    @property
    def complete(self) -> bool:
        return not self.interrupted and self.finished_before + self.ran == self.total


def default_workers() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1


def run_sweep(
    sweep: Sweep,
    folder: str | os.PathLike[str],
    workers: int | None = None,
    ray_address: str | None = None,
    show_progress: bool = True,
    retry_errors: bool = False,
) -> SweepSummary:
    """Run every run of ``sweep`` not yet recorded in ``folder`` (created; its parent must
    exist). ``ray_address``: ``None`` for local worker processes, ``"local"`` to start a
    Ray instance on this machine, else the address of a running cluster."""
    folder = Path(folder)
    if not folder.parent.is_dir():
        raise ReconfigError(f"output folder's parent {str(folder.parent)!r} does not exist")
    if folder.exists() and not folder.is_dir():
        raise ReconfigError(f"output {str(folder)!r} exists and is not a folder")
    if workers is None:
        workers = sweep.workers if sweep.workers is not None else default_workers()
    if workers < 1:
        raise ReconfigError(f"workers: got {workers}; allowed: an integer >= 1")
    (folder / "runs").mkdir(parents=True, exist_ok=True)
    with ResultsFile(folder) as results:  # locked: this sweep alone writes the folder now
        for stale in folder.rglob(".*.tmp"):  # an atomic write that a kill cut short
            stale.unlink(missing_ok=True)
        finished, warnings = read_results(folder)
        if results.cut:
            warnings.append(f"{results.path}: cut off its last line, cut short (a killed sweep)")
        keep = {r for r, rec in finished.items() if not (retry_errors and rec["status"] == "error")}
        todo = [run for run in sweep.runs if run.run_id not in keep]
        summary = SweepSummary(total=len(sweep.runs), finished_before=len(sweep.runs) - len(todo))
        say = tqdm.write if show_progress else (lambda *a, **k: None)
        for warning in warnings:
            say(f"warning: {warning}", file=sys.stderr)
        where = f"Ray ({ray_address})" if ray_address else f"{workers} local worker process(es)"
        say(
            f"sweep {sweep.name!r}: {summary.total} runs, {summary.finished_before} finished "
            f"earlier, {len(todo)} to run on {where}"
        )
        if todo:
            with StopSignals() as stop:
                _run(
                    sweep,
                    folder,
                    todo,
                    workers,
                    ray_address,
                    show_progress,
                    results,
                    summary,
                    say,
                    stop,
                )
    return summary


class StopSignals:
    """While entered, SIGINT and SIGTERM are noted (the first in :attr:`signum`), not
    raised: the sweep looks at :attr:`signum` between records, so no signal cuts a
    record or a plan short. Outside the main thread (where Python has no signal
    handlers) it does nothing and a Ctrl-C raises ``KeyboardInterrupt`` as usual."""

    def __init__(self) -> None:
        self.signum = 0
        self._previous: dict[int, Any] = {}

    def install(self) -> None:
        """Take (or take back: Ray's ``init`` sets its own SIGTERM handler) the signals."""
        if threading.current_thread() is not threading.main_thread():
            return
        for number in STOP_SIGNALS:
            previous = signal.signal(number, self._note)
            if previous is not self._note:
                self._previous.setdefault(number, previous)

    def _note(self, signum: int, frame: Any) -> None:
        self.signum = self.signum or signum

    def __enter__(self) -> StopSignals:
        self.install()
        return self

    def __exit__(self, *exc) -> None:
        for number, previous in self._previous.items():
            signal.signal(number, signal.SIG_DFL if previous is None else previous)
        self._previous.clear()


def _run(sweep, folder, todo, workers, ray_address, show_progress, results, summary, say, stop):
    """Run ``todo`` and record each output as it comes (see :func:`run_sweep`)."""
    scene_files = _copy_scenes(sweep, folder)
    t0 = time.perf_counter()
    specs = [{**asdict(run), "run": run.run_id} for run in todo]
    by_id = {run.run_id: run for run in todo}
    bar = tqdm(
        total=len(todo),
        desc=f"sweep {sweep.name}",
        unit="run",
        file=sys.stderr,
        disable=None if show_progress else True,
        dynamic_ncols=True,
    )
    outputs = (
        _ray_outputs(specs, ray_address, workers, stop)
        if ray_address
        else _local_outputs(specs, workers, stop)
    )
    try:
        for output in outputs:
            record = output["record"]
            run = by_id[record["run"]]
            record["sweep"] = sweep.name
            record["scene_file"] = scene_files[run.scene_sha256].relative_to(folder).as_posix()
            record["plan"] = _write_run_plan(folder, run, output["plan"], scene_files)
            results.append(record)
            summary.ran += 1
            status = record["status"]
            summary.statuses[status] = summary.statuses.get(status, 0) + 1
            bar.update(1)
            elapsed = time.perf_counter() - t0
            left = elapsed / summary.ran * (len(todo) - summary.ran)
            error = f" ({record['message'][:120]})" if status == "error" else ""
            say(
                f"[{summary.finished_before + summary.ran}/{summary.total}] "
                f"{run.run_id}: {status} in {record['wall_s']:.1f} s{error}; "
                f"about {_duration(left)} left"
            )
    except KeyboardInterrupt:  # not in the main thread: no StopSignals
        stop.signum = stop.signum or signal.SIGINT
    except BrokenProcessPool:
        summary.interrupted = "a worker process died (out of memory?)"
    finally:
        if stop.signum:
            say(f"{signal.Signals(stop.signum).name}: stopping the sweep and its workers")
        outputs.close()  # ends the workers (or Ray tasks) of runs not recorded
        bar.close()
        summary.seconds = time.perf_counter() - t0
    if stop.signum:
        summary.stop_signal = stop.signum
        summary.interrupted = f"interrupted by {signal.Signals(stop.signum).name}"
    return summary


def _duration(seconds: float) -> str:
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def _copy_scenes(sweep: Sweep, folder: Path) -> dict[str, Path]:
    """Copy every scene into ``folder/scenes`` once; sha256 -> the copy's path."""
    (folder / "scenes").mkdir(exist_ok=True)
    copies = {}
    for scene in sweep.scenes:
        copy = folder / "scenes" / f"{scene.name}-{scene.sha256[:8]}.toml"
        if not copy.exists():
            with atomic_path(copy) as temporary:
                shutil.copyfile(scene.source, temporary)
        copies[scene.sha256] = copy
    return copies


def _write_run_plan(folder: Path, run: RunSpec, plan: dict | None, scenes) -> str | None:
    """Write a run's plan as ``runs/<id>/plan.json`` (atomically), naming its scene copy;
    its path relative to ``folder``, or None for a run that made no plan."""
    if plan is None:
        return None
    run_folder = folder / "runs" / run.run_id
    run_folder.mkdir(exist_ok=True)
    document = dict(plan)
    document["scene_file"] = os.path.relpath(scenes[run.scene_sha256], run_folder)
    write_plan(run_folder / "plan.json", document)
    return (run_folder / "plan.json").relative_to(folder).as_posix()


def _local_outputs(specs: list[dict], workers: int, stop: StopSignals) -> Iterator[dict]:
    """Run ``specs`` in ``workers`` spawned processes; their outputs as they finish. It
    ends when every run has finished or ``stop`` has a signal (outputs already finished
    are given first). Ending any other way, or closed before the end, it terminates the
    worker processes and waits for them: none outlives the sweep."""
    context = multiprocessing.get_context("spawn")  # JAX is not fork-safe
    others = set(multiprocessing.active_children())
    executor = ProcessPoolExecutor(
        max_workers=min(workers, len(specs)),
        mp_context=context,
        initializer=start_local_worker,
        initargs=(worker_environment(1), os.getpid()),
    )
    pending = set()
    try:
        pending = {executor.submit(execute_run, spec) for spec in specs}
        while pending and not stop.signum:
            done, pending = wait(pending, timeout=POLL_S, return_when=FIRST_COMPLETED)
            for future in done:
                yield future.result()
    finally:
        if pending:  # stopped: no run starts now, and the runs under way are ended
            executor.shutdown(wait=False, cancel_futures=True)
            end_processes(set(multiprocessing.active_children()) - others, WORKER_GRACE_S)
        executor.shutdown(wait=True)


def end_processes(processes, grace_s: float) -> None:
    """Terminate ``processes`` (``multiprocessing`` processes: SIGTERM), kill those still
    alive after ``grace_s`` seconds (SIGKILL) and wait for every one to end."""
    for process in processes:
        process.terminate()
    deadline = time.monotonic() + grace_s
    for process in processes:
        process.join(max(0.0, deadline - time.monotonic()))
    for process in processes:
        if process.is_alive():
            process.kill()
        process.join()


def _ray_outputs(
    specs: list[dict], address: str, workers: int, stop: StopSignals
) -> Iterator[dict[str, Any]]:
    """Run ``specs`` as Ray tasks (one CPU each); their outputs as they finish, until
    ``stop`` has a signal. Ending early, it cancels the tasks not finished (``force``:
    Ray kills the worker processes running them); at its end it shuts Ray down, which
    stops the processes of a Ray instance that ``"local"`` started here."""
    try:
        import ray
    except ImportError:
        raise ReconfigError(
            "--ray needs Ray, which is not installed; allowed: install it with "
            "pip install 'reconfig[ray]', or run without --ray (local worker processes)"
        ) from None
    env = worker_environment(1)
    common = dict(runtime_env={"env_vars": env}, log_to_driver=False, logging_level="ERROR")
    try:
        if address == "local":
            ray.init(num_cpus=workers, include_dashboard=False, **common)
        else:
            ray.init(address=address, **common)
    except (ConnectionError, ValueError, RuntimeError) as error:
        raise ReconfigError(f"--ray {address}: cannot connect to a Ray cluster: {error}") from None
    stop.install()  # ray.init replaced the SIGTERM handler
    pending = []
    try:
        task = ray.remote(num_cpus=1, max_retries=1)(_ray_task)
        pending = [task.remote(spec, env) for spec in specs]
        while pending and not stop.signum:
            done, pending = ray.wait(pending, num_returns=1, timeout=POLL_S)
            for ref in done:
                yield ray.get(ref)
    finally:
        for ref in pending:
            try:
                ray.cancel(ref, force=True)
            except Exception:  # finished meanwhile, or the cluster is gone: nothing to end
                pass
        ray.shutdown()


def _ray_task(spec: dict, env: dict) -> dict[str, Any]:
    configure_worker(env)
    return execute_run(spec)


def format_summary(sweep: Sweep, summary: SweepSummary, folder: Path) -> str:
    counts = ", ".join(f"{n} {s}" for s, n in sorted(summary.statuses.items())) or "none"
    line = (
        f"sweep {sweep.name!r}: {summary.finished_before + summary.ran} of {summary.total} "
        f"runs recorded ({summary.finished_before} earlier; this time {summary.ran}: "
        f"{counts}) in {summary.seconds:.0f} s; {folder / 'results.jsonl'}"
    )
    if summary.interrupted:
        line += f"\n  stopped: {summary.interrupted}; start the same sweep again to resume"
    return line
