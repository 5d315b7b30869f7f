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
"""

from __future__ import annotations

import multiprocessing
import os
import shutil
import sys
import time
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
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
from reconfig.sweeps.worker import configure_worker, execute_run, worker_environment


@dataclass
class SweepSummary:
    total: int
    finished_before: int
    ran: int = 0
    statuses: dict[str, int] = field(default_factory=dict)
    interrupted: str = ""
    """Why the sweep stopped before its last run ("" when it did not)."""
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
            _run(sweep, folder, todo, workers, ray_address, show_progress, results, summary, say)
    return summary


def _run(sweep, folder, todo, workers, ray_address, show_progress, results, summary, say):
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
        _ray_outputs(specs, ray_address, workers) if ray_address else _local_outputs(specs, workers)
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
    except KeyboardInterrupt:
        summary.interrupted = "interrupted"
    except BrokenProcessPool:
        summary.interrupted = "a worker process died (out of memory?)"
    finally:
        outputs.close()
        bar.close()
        summary.seconds = time.perf_counter() - t0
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


def _local_outputs(specs: list[dict], workers: int) -> Iterator[dict[str, Any]]:
    """Run ``specs`` in ``workers`` spawned processes; their outputs as they finish.
    Closing the generator cancels what has not started."""
    context = multiprocessing.get_context("spawn")  # JAX is not fork-safe
    executor = ProcessPoolExecutor(
        max_workers=min(workers, len(specs)),
        mp_context=context,
        initializer=configure_worker,
        initargs=(worker_environment(1),),
    )
    try:
        futures = [executor.submit(execute_run, spec) for spec in specs]
        for future in as_completed(futures):
            yield future.result()
    finally:
        executor.shutdown(wait=False, cancel_futures=True)


def _ray_outputs(specs: list[dict], address: str, workers: int) -> Iterator[dict[str, Any]]:
    """Run ``specs`` as Ray tasks (one CPU each); their outputs as they finish."""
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
    try:
        task = ray.remote(num_cpus=1, max_retries=1)(_ray_task)
        pending = [task.remote(spec, env) for spec in specs]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                yield ray.get(ref)
    finally:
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
