"""Checks of spatial poses and quaternions in scene files: ``[x, y, z, qw, qx, qy, qz]``
with a unit quaternion, scalar first (``| |q| - 1 |`` within :data:`UNIT_TOLERANCE`,
then normalised). Used by the spatial scene reader and the robots' ``base``."""

from __future__ import annotations

import math
from typing import Any

from reconfig.config.settings import Number, Numbers, Problems

UNIT_TOLERANCE = 1e-6
"""Largest accepted ``| |q| - 1 |`` of a quaternion in a scene file."""


class _WithUnitQuaternion:
    """Check for ``size`` numbers whose last four are a unit quaternion (scalar first),
    returned with the quaternion normalised."""

    def __init__(self, size: int, what: str):
        self.size, self.what = size, what

    def describe(self) -> str:
        return self.what

    def read(self, value: Any, path: str, problems: Problems) -> tuple[float, ...] | None:
        numbers = Numbers(self.size, Number(), self.what).read(value, path, problems)
        if numbers is None:
            return None
        q = _unit(numbers[-4:], path, problems)
        return None if q is None else (*numbers[:-4], *q)


POSE = _WithUnitQuaternion(
    7, "[x, y, z, qw, qx, qy, qz]: a position (m) and a unit quaternion, scalar first"
)
"""Check for a spatial pose ``[x, y, z, qw, qx, qy, qz]`` with a unit quaternion."""
QUATERNION = _WithUnitQuaternion(4, "[qw, qx, qy, qz]: a unit quaternion, scalar first")


def _unit(q, path: str, problems: Problems) -> tuple[float, ...] | None:
    norm = math.sqrt(sum(x * x for x in q))
    if abs(norm - 1.0) > UNIT_TOLERANCE:
        problems.add(
            path,
            f"the quaternion has norm {norm:.9g}; allowed: a unit quaternion (norm within "
            f"{UNIT_TOLERANCE:g} of 1)",
        )
        return None
    return tuple(x / norm for x in q)
