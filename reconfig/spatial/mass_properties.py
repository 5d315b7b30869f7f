"""Mass properties of the spatial object shapes (uniform density), in the OBJECT frame.

Every shape here is centred at the object origin with its symmetry axes along the object
axes, so the centre of mass is the origin and the inertia tensor about it is diagonal:

- sphere of radius ``r``: ``2/5 m r^2`` about every axis;
- ellipsoid with semi-axes ``(a, b, c)``: ``m/5 (b^2 + c^2, a^2 + c^2, a^2 + b^2)``;
- cylinder of radius ``r`` and length ``L`` about z: ``m/12 (3 r^2 + L^2)`` about x and y,
  ``m r^2 / 2`` about z.

Mass in kg, lengths in m, inertia in kg m^2.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import NamedTuple

import numpy as np


class MassProperties(NamedTuple):
    mass: float  # kg
    com: np.ndarray  # (3,) m, object frame
    inertia: np.ndarray  # (3, 3) kg m^2, about the COM, object axes


def mass_properties(shape_name: str, dims: Mapping[str, object], mass: float) -> MassProperties:
    """Mass properties of a uniform solid ``shape_name`` (``sphere``, ``ellipsoid`` or
    ``cylinder``) of ``mass`` kg, with ``dims`` keyed as in the scene file (``radius``;
    ``semi_axes``; ``radius`` and ``length``)."""
    if not mass > 0:
        raise ValueError(f"mass must be > 0 kg, got {mass}")
    if shape_name == "sphere":
        r = float(dims["radius"])
        moments = np.full(3, 0.4 * mass * r * r)
    elif shape_name == "ellipsoid":
        a, b, c = (float(x) for x in dims["semi_axes"])
        moments = mass / 5.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
    elif shape_name == "cylinder":
        r, length = float(dims["radius"]), float(dims["length"])
        transverse = mass / 12.0 * (3.0 * r * r + length * length)
        moments = np.array([transverse, transverse, 0.5 * mass * r * r])
    else:
        raise ValueError(
            f"unknown object shape {shape_name!r}: expected sphere, ellipsoid, cylinder"
        )
    return MassProperties(float(mass), np.zeros(3), np.diag(moments))
