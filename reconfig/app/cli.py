"""The ``reconfig`` command line.

Every user error is a :class:`~reconfig.errors.ReconfigError`: it is printed without a
traceback and the command exits with status 2. A check that finds an invalid grasp
exits with status 1.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from reconfig.app.runtime import enable_compilation_cache, use_every_core
from reconfig.errors import ReconfigError

EXIT_OK, EXIT_INVALID, EXIT_USAGE = 0, 1, 2


def _check(args: argparse.Namespace) -> int:
    from reconfig.config.loading import load_scene
    from reconfig.world import world_for

    scene = load_scene(args.scene)
    world = world_for(scene)
    report = world.check(scene)
    print(world.format_check(report))
    return EXIT_OK if report.valid else EXIT_INVALID


def _show(args: argparse.Namespace) -> int:
    from reconfig.config.loading import load_scene
    from reconfig.world import world_for

    output = _output_file(args.output, ".png")
    scene = load_scene(args.scene)
    report = world_for(scene).save_scene_figure(scene, output)
    print(f"wrote {output}")
    if not report.valid:
        print("note: the start is not a valid grasp; run `reconfig check` for the reasons")
    return EXIT_OK


def _plan(args: argparse.Namespace) -> int:
    from reconfig.app.progress import TerminalProgress
    from reconfig.io.plan_outputs import write_plan_outputs
    from reconfig.pipeline import plan

    folder = Path(args.output)
    if not folder.parent.is_dir():
        raise ReconfigError(f"output folder's parent {str(folder.parent)!r} does not exist")
    if folder.exists() and not folder.is_dir():
        raise ReconfigError(f"output {args.output!r} exists and is not a folder")
    scene = _scene_with_overrides(args)
    with TerminalProgress(enabled=not args.quiet) as progress:
        result = plan(scene, progress)
    written = write_plan_outputs(result, scene, folder)
    print(_plan_summary(scene, result, written[-1]))
    return EXIT_OK if result.solved else EXIT_INVALID


def _scene_with_overrides(args: argparse.Namespace):
    from reconfig.config.loading import load_scene, override_settings
    from reconfig.config.settings import parse_override

    overrides = {}
    for text in args.set or ():
        table, key, value = parse_override(text)
        overrides[f"{table}.{key}"] = value
    if args.seed is not None:
        overrides["annealer.seed"] = args.seed
    if args.chains is not None:
        overrides["annealer.chains"] = args.chains
    if args.iterations is not None:
        overrides["annealer.iterations"] = args.iterations
    scene = load_scene(args.scene)
    return override_settings(scene, overrides) if overrides else scene


def _plan_summary(scene, result, plan_path: Path) -> str:
    stats = result.document["stats"]
    t = result.timings
    steps = len(result.document["steps"])
    head = f"{result.status} {scene.name!r}: {steps} steps, {stats['segments']} segments"
    figures = (
        f"{len(stats['attempts'])} local attempts, {stats['replans']} replans, "
        f"A* {stats['astar_expansions']} expansions; {t['total_s']:.1f} s "
        f"(compile {t['compile_s']:.1f} s); wrote {plan_path}"
    )
    line = f"{head} ({figures})"
    if not result.solved:
        line += f"\n  why: {result.message}"
    elif result.message:
        line += f"\n  note: {result.message}"
    nonfinite = stats.get("nonfinite_proposals", 0)
    if nonfinite:
        line += (
            f"\n  note: {nonfinite} candidate motions had a NaN or infinite energy and were "
            "rejected (stats.attempts[].nonfinite_proposals in plan.json)"
        )
    return line


def _verify(args: argparse.Namespace) -> int:
    from reconfig.verify import format_report, verify_file

    report = verify_file(args.plan, args.scene)
    print(format_report(report))
    return EXIT_OK if report.ok else EXIT_INVALID


def _animate(args: argparse.Namespace) -> int:
    from reconfig.io.plan_file import read_plan
    from reconfig.verify import scene_for_plan
    from reconfig.world import world_for

    output = _output_file(args.output, ".gif")
    plan = read_plan(args.plan)
    scene = scene_for_plan(args.plan, plan, args.scene)
    world_for(scene).save_plan_animation(
        output, scene, plan, fps=args.fps, max_frames=args.max_frames
    )
    print(f"wrote {output} ({len(plan['steps'])} plan steps)")
    return EXIT_OK


def _view(args: argparse.Namespace) -> int:
    from reconfig.io.plan_file import read_plan
    from reconfig.verify import scene_for_plan
    from reconfig.viewer import write_plan_page

    output = _output_file(args.output, ".html")
    if args.max_frames < 1:
        raise ReconfigError(f"--max-frames: {args.max_frames}; allowed: an integer >= 1")
    plan = read_plan(args.plan)
    scene = scene_for_plan(args.plan, plan, args.scene)
    write_plan_page(output, scene, plan, max_frames=args.max_frames)
    size = output.stat().st_size
    print(f"wrote {output} ({len(plan['steps'])} plan steps, {size / 1e6:.1f} MB)")
    return EXIT_OK


def _simulate(args: argparse.Namespace) -> int:
    from reconfig.replay.replay_settings import ReplaySettings
    from reconfig.replay.simulate_command import simulate

    settings = ReplaySettings(
        mu=args.mu,
        squeeze_scale=args.squeeze_scale,
        max_position_error=args.max_position_error,
        max_rotation_error=args.max_rotation_error,
        step_time=args.step_time,
        max_tip_speed=args.max_tip_speed,
    )
    outcome = simulate(args.plan, args.scene, args.output, settings)
    print(outcome.summary)
    return EXIT_OK if outcome.passed else EXIT_INVALID


def _sweep(args: argparse.Namespace) -> int:
    from reconfig.sweeps.runner import format_summary, run_sweep
    from reconfig.sweeps.sweep_file import load_sweep

    sweep = load_sweep(args.sweep)
    folder = Path(args.output)
    summary = run_sweep(
        sweep,
        folder,
        workers=args.workers,
        ray_address=args.ray,
        show_progress=not args.quiet,
        retry_errors=args.retry_errors,
    )
    print(format_summary(sweep, summary, folder))
    if summary.stop_signal:  # 130 for SIGINT, 143 for SIGTERM (the shells' 128 + signal)
        return 128 + summary.stop_signal
    if not summary.complete or summary.statuses.get("error"):
        return EXIT_INVALID
    return EXIT_OK


def _report(args: argparse.Namespace) -> int:
    from reconfig.sweeps.report import write_report

    text, paths, warnings = write_report(args.folder, args.output)
    for warning in warnings:
        print(f"warning: {warning}", file=sys.stderr)
    print(text)
    print("wrote " + ", ".join(str(p) for p in paths))
    return EXIT_OK


def _output_file(path: str, suffix: str) -> Path:
    """``path`` as an output file, checked before any work: right suffix, existing folder."""
    output = Path(path)
    if output.suffix.lower() != suffix:
        raise ReconfigError(f"output {path!r} must be a {suffix} file")
    if not output.parent.is_dir():
        raise ReconfigError(f"output folder {str(output.parent)!r} does not exist; create it first")
    return output


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="reconfig",
        description="Plan how dextrous robot agents reconfigure a grasped object.",
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    check = commands.add_parser(
        "check",
        help="validate a scene and check that its start is a valid grasp",
        description="Validate SCENE, solve each agent's inverse kinematics at its initial "
        "contact and find contact forces that hold the object. Exit status 0 for a valid "
        "grasp, 1 for an invalid one, 2 for an unreadable or invalid scene.",
    )
    check.add_argument("scene", help="scene file (TOML, see FORMATS.md)")
    check.set_defaults(run=_check)

    show = commands.add_parser(
        "show",
        help="draw a scene: obstacles, object at start and goal, arms, contacts, cones",
        description="Draw SCENE to a PNG: obstacles, the object at start and goal, the arms "
        "at their initial configuration, contact normals, friction cones and holding forces.",
    )
    show.add_argument("scene", help="scene file (TOML)")
    show.add_argument(
        "-o", "--output", default="scene.png", help="PNG to write (default scene.png)"
    )
    show.set_defaults(run=_show)

    plan = commands.add_parser(
        "plan",
        help="plan a scene: A* subgoals, annealed contact motions, refined forces",
        description="Plan SCENE from its start to its goal and write OUTDIR/plan.json "
        "(FORMATS.md), the energy traces (traces.npz), figures (path.png, "
        "convergence.png, forces.png), timings.json and a copy of the scene. Exit status "
        "0 when solved, 1 when the plan failed (plan.json says why), 2 for bad input.",
    )
    plan.add_argument("scene", help="scene file (TOML)")
    plan.add_argument("-o", "--output", required=True, help="output folder (created)")
    plan.add_argument("--seed", type=int, help="annealer seed (overrides annealer.seed)")
    plan.add_argument("--chains", type=int, help="annealing chains (annealer.chains)")
    plan.add_argument("--iterations", type=int, help="iterations per segment")
    plan.add_argument(
        "--set",
        action="append",
        metavar="TABLE.KEY=VALUE",
        help="override a scene setting, e.g. --set planner.position_step=0.02 (repeatable)",
    )
    plan.add_argument("-q", "--quiet", action="store_true", help="no progress display")
    plan.set_defaults(run=_plan)

    verify = commands.add_parser(
        "verify",
        help="re-check every constraint of a plan from the plan and its scene alone",
        description="Re-check every constraint of MODEL.md §2 at every step of PLAN: contact "
        "on both surfaces, equilibrium, friction per mode (with the slip direction of "
        "sliding contacts), joint and torque limits, collisions, continuity, start and "
        "goal. Prints the worst residual per constraint. Exit status 0 when every "
        "residual is within its tolerance, 1 otherwise, 2 for an unreadable plan.",
    )
    verify.add_argument("plan", help="plan file (JSON, FORMATS.md)")
    verify.add_argument(
        "--scene", help="scene file (default: the plan's scene_file, beside the plan)"
    )
    verify.set_defaults(run=_verify)

    animate = commands.add_parser(
        "animate",
        help="animate a plan as a GIF: object, arms, contact forces, obstacles",
        description="Draw PLAN as an animated GIF: the object, the arms, the contact forces "
        "as arrows and the obstacles at every step (subsampled to --max-frames).",
    )
    animate.add_argument("plan", help="plan file (JSON)")
    animate.add_argument("-o", "--output", default="plan.gif", help="GIF to write")
    animate.add_argument("--scene", help="scene file (default: the plan's scene_file)")
    animate.add_argument("--fps", type=int, default=15, help="frames per second (15)")
    animate.add_argument("--max-frames", type=int, default=120, help="most frames (120)")
    animate.set_defaults(run=_animate)

    view = commands.add_parser(
        "view",
        help="view a plan in 3D in the browser: one self-contained HTML file",
        description="Write PLAN as one self-contained HTML page (plotly.js embedded: it opens "
        "offline by double-click): the object, obstacles, arms or robots, the object's "
        "path, contact points coloured by mode, contact forces as arrows, friction cones "
        "(shown from the legend) and the goal as a ghost, with orbit, pan and zoom, a "
        "timeline slider, play/pause and step keys (left and right arrows). Planar plans "
        "lie on the floor. The frames are the steps `reconfig animate` shows.",
    )
    view.add_argument("plan", help="plan file (JSON)")
    view.add_argument("-o", "--output", default="plan.html", help="HTML to write (plan.html)")
    view.add_argument("--scene", help="scene file (default: the plan's scene_file)")
    view.add_argument("--max-frames", type=int, default=120, help="most frames (120)")
    view.set_defaults(run=_view)

    simulate = commands.add_parser(
        "simulate",
        help="replay a plan in MuJoCo and measure the object's errors against it",
        description="Replay PLAN in MuJoCo: the object free, fingertip spheres driven "
        "along the plan with the planned forces (elliptic cones at each agent's mu), "
        "slowly, after a settle at the start grasp. Writes DIR/replay.json (per-step "
        "errors, slips, forces, verdict) and DIR/replay.png. Exit status 0 when the "
        "object is not dropped and its worst position and rotation errors are within the "
        "thresholds, 1 otherwise, 2 for bad input (nothing written).",
    )
    simulate.add_argument("plan", help="plan file (JSON, FORMATS.md)")
    simulate.add_argument("--scene", help="scene file (default: the plan's scene_file)")
    simulate.add_argument("-o", "--output", help="output folder (default: the plan's folder)")
    simulate.add_argument("--max-position-error", type=float, default=0.005, help="m (0.005)")
    simulate.add_argument("--max-rotation-error", type=float, default=0.05, help="rad (0.05)")
    simulate.add_argument("--mu", type=float, help="override every fingertip's friction")
    simulate.add_argument(
        "--squeeze-scale", type=float, default=1.0, help="factor on planned normal forces (1)"
    )
    simulate.add_argument(
        "--step-time", type=float, default=0.1, help="s per plan step, at least (0.1)"
    )
    simulate.add_argument(
        "--max-tip-speed",
        type=float,
        default=0.05,
        help="m/s: a step lasts longer where a fingertip would move faster (0.05)",
    )
    simulate.set_defaults(run=_simulate)

    sweep = commands.add_parser(
        "sweep",
        help="run a benchmark sweep: scenes x seeds x methods x settings, resumably",
        description="Plan every run of SWEEP (a TOML file: scenes, seeds, methods, a grid "
        "or list of settings; see reconfig/sweeps/sweep_file.py) in parallel worker processes, "
        "or as Ray tasks with --ray. Each finished run appends one line to "
        "OUTDIR/results.jsonl and writes OUTDIR/runs/<run>/plan.json; a sweep started "
        "again skips every run already recorded. Exit status 0 when every run is "
        "recorded, 1 when a run raised an error or the sweep stopped early, 2 for bad "
        "input, 130 when stopped by SIGINT (Ctrl-C), 143 by SIGTERM: either ends the "
        "worker processes (or cancels the Ray tasks) and keeps every run recorded.",
    )
    sweep.add_argument("sweep", help="sweep file (TOML)")
    sweep.add_argument("-o", "--output", required=True, help="output folder (created)")
    sweep.add_argument(
        "--workers",
        type=int,
        help="local worker processes (default: the sweep's, else one per core)",
    )
    sweep.add_argument(
        "--ray",
        metavar="ADDRESS",
        help="run the runs as tasks on the Ray cluster at ADDRESS; 'local' starts one here",
    )
    sweep.add_argument(
        "--retry-errors", action="store_true", help="run again the runs recorded as errors"
    )
    sweep.add_argument("-q", "--quiet", action="store_true", help="no progress display")
    sweep.set_defaults(run=_sweep)

    report = commands.add_parser(
        "report",
        help="summarise a sweep: markdown table and figures",
        description="Read FOLDER/results.jsonl (from `reconfig sweep`) and write "
        "report.md (per scene, method and setting: success rate, median final energy, "
        "median wall time), chains.png (success rate and wall time against chains) and "
        "energy.png (first segment's energy against iteration, spread across seeds).",
    )
    report.add_argument("folder", help="the sweep's output folder")
    report.add_argument("-o", "--output", help="folder for the report (default: FOLDER)")
    report.set_defaults(run=_report)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    use_every_core()
    parser = build_parser()
    args = parser.parse_args(argv)
    enable_compilation_cache()
    try:
        return args.run(args)
    except ReconfigError as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


def run() -> None:
    """The console entry point: :func:`main`, then exit. After an interrupt the process
    ends at once (``os._exit``, streams flushed): XLA may still be compiling in its own
    threads, and tearing the interpreter down under them can crash it (a segfault instead
    of exit status 130). Outputs are written atomically, so nothing is left to finish."""
    code = main()
    if code == 130:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":  # pragma: no cover
    run()
