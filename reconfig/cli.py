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

from reconfig.errors import ReconfigError

EXIT_OK, EXIT_INVALID, EXIT_USAGE = 0, 1, 2


def _check(args: argparse.Namespace) -> int:
    from reconfig.grasp_check import check_grasp, format_report
    from reconfig.scene import load_scene

    report = check_grasp(load_scene(args.scene))
    print(format_report(report))
    return EXIT_OK if report.valid else EXIT_INVALID


def _show(args: argparse.Namespace) -> int:
    from reconfig.figures.scene_view import save_scene_figure
    from reconfig.grasp_check import check_grasp
    from reconfig.scene import load_scene

    output = _output_file(args.output, ".png")
    scene = load_scene(args.scene)
    report = check_grasp(scene)
    forces = None
    if report.holding and report.holding[0].solution.solved:
        forces = _world_forces(report)
    save_scene_figure(scene, output, placements=report.placements, forces=forces)
    print(f"wrote {output}")
    if not report.valid:
        print("note: the start is not a valid grasp; run `reconfig check` for the reasons")
    return EXIT_OK


def _output_file(path: str, suffix: str) -> Path:
    """``path`` as an output file, checked before any work: right suffix, existing folder."""
    output = Path(path)
    if output.suffix.lower() != suffix:
        raise ReconfigError(f"output {path!r} must be a {suffix} file")
    if not output.parent.is_dir():
        raise ReconfigError(f"output folder {str(output.parent)!r} does not exist; create it first")
    return output


def _world_forces(report):
    """The at-rest holding forces as world vectors on the object, N."""
    forces = report.holding[0].solution.forces
    return [
        f[0] * p.tangent + f[1] * p.normal for f, p in zip(forces, report.placements, strict=True)
    ]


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
    return parser


def enable_compilation_cache() -> None:
    """Keep compiled kernels between runs (JAX's persistent cache), so a second command
    on a scene of the same shape skips compilation. ``RECONFIG_CACHE_DIR`` names the
    folder (default ``~/.cache/reconfig/jax``); ``RECONFIG_CACHE_DIR=off`` disables it."""
    import jax

    folder = os.environ.get("RECONFIG_CACHE_DIR") or str(Path.home() / ".cache/reconfig/jax")
    if folder.lower() == "off":
        return
    jax.config.update("jax_compilation_cache_dir", folder)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.05)


def main(argv: Sequence[str] | None = None) -> int:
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


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
