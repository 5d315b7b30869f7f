"""What both worlds' ``reconfig check`` share: a report's problems, the validation that
raises them, and the text report's closing verdict.

A world's grasp check (``reconfig.planar.grasp_check``, ``reconfig.spatial.grasp_check``)
returns a report with a ``problems`` list (one message per reason the start is not a
valid grasp, each naming its scene key); :func:`validate` turns a non-empty list into a
:class:`~reconfig.errors.SceneError` and :func:`verdict_lines` ends the printed report.
"""

from __future__ import annotations

from collections.abc import Callable

from reconfig.errors import SceneError

__all__ = ["validate", "verdict_lines"]


def validate(check: Callable, scene):
    """``check(scene)``'s report, raising :class:`SceneError` with every problem found."""
    report = check(scene)
    if report.problems:
        raise SceneError(report.problems, scene.source)
    return report


def verdict_lines(problems: list[str], valid: str, invalid: str) -> list[str]:
    """The report's last lines: ``valid`` when there are no problems, else the header
    ``invalid`` (``{count}`` is replaced by their number) and one ``  - `` line each."""
    if not problems:
        return [valid]
    return [invalid.format(count=len(problems))] + [f"  - {p}" for p in problems]
