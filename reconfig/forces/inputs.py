"""Input checks shared by the host force solvers (:mod:`reconfig.forces.cone_qp`,
:mod:`reconfig.planar.forces`): arrays of a given shape, normal-force bounds, friction
coefficients. Each failure is a :class:`~reconfig.errors.ReconfigError` naming the input.
"""

from __future__ import annotations

import numpy as np

from reconfig.errors import ReconfigError

__all__ = ["checked_array", "check_friction", "check_normal_bounds"]


def checked_array(value, name: str, shape: tuple, finite: bool = True) -> np.ndarray:
    """``value`` as float64 of exactly ``shape`` (``-1`` = any length), else a clear error."""
    array = np.asarray(value, np.float64)
    if array.ndim != len(shape) or any(
        s not in (-1, a) for s, a in zip(shape, array.shape, strict=True)
    ):
        wanted = "(" + ", ".join("any" if s == -1 else str(s) for s in shape) + ")"
        raise ReconfigError(f"{name} has shape {array.shape}; expected {wanted}")
    if finite and not np.all(np.isfinite(array)):
        raise ReconfigError(f"{name} must be finite")
    return array


def check_normal_bounds(f_min, f_max) -> tuple[float, float]:
    f_min, f_max = float(f_min), float(f_max)
    if not (np.isfinite(f_min) and f_min >= 0.0):
        raise ReconfigError(f"f_min must be a finite number >= 0 N, got {f_min}")
    if not f_max > f_min:
        raise ReconfigError(f"f_max must be > f_min ({f_min} N), got {f_max}")
    return f_min, f_max


def check_friction(mu) -> np.ndarray:
    mu = checked_array(mu, "mu", (-1,))
    if np.any(mu < 0):
        raise ReconfigError(f"mu must be >= 0 at every contact, got {mu}")
    return mu
