"""The friction margin of holding contacts (MODEL.md §4, "keep a margin"), both worlds.

A holding (fixed or rolling) contact's *friction usage* is ``u = |f_t| / (mu |f_n|)``
and its margin ``1 - u``. Minimum-norm forces put every holding contact on the edge of
its cone (``u = 1``). :func:`solve_with_margin` instead finds the largest common margin
``s <= target`` at which a step's forces still exist, solving the step's force problem
in the shrunken cones ``|f_t| <= (1 - s) mu |f_n|`` of its holding contacts (sliding
contacts keep their Coulomb ray at the full ``mu``), and returns the minimum-norm forces
at that margin:

1. one solve at ``s = target`` (it usually holds: one QP, as without a margin);
2. else one at ``s = 0`` (the plain problem: when it fails the step fails as before);
3. else bisection on ``s`` in ``[0, target]`` down to :data:`MARGIN_RESOLUTION`.

Feasibility in ``s`` is monotone (a smaller cone is a subset of a larger one), so the
bisection brackets the largest feasible margin ``s*`` from below: the margin returned is
within :data:`MARGIN_RESOLUTION` of ``min(s*, target)`` and never above it.

Forces are in contact frames with the normal component last: planar ``(f_t, f_n)``,
spatial ``(f_x, f_y, f_z)``, N, on the object (``f_n < 0`` pushes inward).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import TypeVar

import numpy as np

from kernels.modes import SLIDE
from reconfig.errors import ReconfigError

__all__ = [
    "MARGIN_RESOLUTION",
    "check_target_margin",
    "friction_usages",
    "holding_friction",
    "min_margins",
    "solve_steps_with_margin",
    "solve_with_margin",
    "world_friction_usages",
]

MARGIN_RESOLUTION = 0.005
"""Bisection stops once the bracket on the common margin is this narrow (a fraction of
the friction): at most ``ceil(log2(target / MARGIN_RESOLUTION))`` extra solves, 6 for
the default target 0.3."""

ROUND_OFF = 1e-12
"""A tangential force below this fraction of the force is round-off (a world-frame force
turned into a contact frame), not a force a frictionless contact cannot carry."""

Solution = TypeVar("Solution")


def holding_friction(mu, modes, margin: float) -> np.ndarray:
    """(n,) the friction coefficients of a force problem at common ``margin``: ``(1 -
    margin) mu`` at holding contacts, ``mu`` at sliding ones (their ray stays put)."""
    mu = np.asarray(mu, np.float64)
    return np.where(np.asarray(modes) == SLIDE, mu, (1.0 - margin) * mu)


def check_target_margin(target) -> float:
    """``target`` as a float in [0, 1), else a clear error."""
    target = float(target)
    if not 0.0 <= target < 1.0:
        raise ReconfigError(f"target_margin must be a number in [0, 1), got {target}")
    return target


def solve_with_margin(
    solve: Callable[[float], Solution], target: float, resolution: float = MARGIN_RESOLUTION
) -> Solution:
    """The minimum-norm forces of one step at the largest common holding margin up to
    ``target``, as ``solve``'s solution with its ``margin`` field set to that margin.

    ``solve(margin)`` solves the step's force problem with the holding contacts' cones
    shrunk to ``(1 - margin) mu`` (:func:`holding_friction`) and returns a solution with
    ``solved`` and a ``margin`` dataclass field. When not even ``margin = 0`` holds, that
    solution comes back (status and reason as without a margin).
    """
    target = check_target_margin(target)
    if not resolution > 0.0:
        raise ReconfigError(f"margin resolution must be > 0, got {resolution}")
    first = solve(target)
    if first.solved or target == 0.0:
        return dataclasses.replace(first, margin=target if first.solved else 0.0)
    best = solve(0.0)
    if not best.solved:
        return dataclasses.replace(best, margin=0.0)
    low, high = 0.0, target
    while high - low > resolution:
        middle = 0.5 * (low + high)
        trial = solve(middle)
        if trial.solved:
            low, best = middle, trial
        else:  # infeasible (or the solver failed): the margin does not hold
            high = middle
    return dataclasses.replace(best, margin=low)


def solve_steps_with_margin(
    solve_step: Callable[[int, np.ndarray], Solution], mu, modes_steps, target: float
) -> list[Solution]:
    """:func:`solve_with_margin` at every step of a segment: ``solve_step(k, step_mu)``
    solves step ``k`` with friction coefficients ``step_mu`` (n,) (the holding contacts'
    already shrunk, :func:`holding_friction`); ``modes_steps`` (K+1, n)."""
    target = check_target_margin(target)

    def at_step(k):
        return lambda margin: solve_step(k, holding_friction(mu, modes_steps[k], margin))

    return [solve_with_margin(at_step(k), target) for k in range(len(modes_steps))]


def friction_usages(forces, mu) -> np.ndarray:
    """(..., n) ``|f_t| / (mu |f_n|)`` per contact: 0 with no tangential force, ``inf``
    with a tangential force and no friction (``mu |f_n| = 0``). ``forces`` (..., n, d)
    in contact frames with the normal component last; ``mu`` (n,)."""
    forces = np.asarray(forces, np.float64)
    return _usages(np.linalg.norm(forces[..., :-1], axis=-1), forces[..., -1], mu)


def world_friction_usages(forces, normals, mu) -> np.ndarray:
    """(..., n) :func:`friction_usages` of world-frame ``forces`` (..., n, d) at contacts
    with unit ``normals`` (..., n, d), the object's outward normals (the plan file's
    ``force`` and ``normal``)."""
    forces, normals = np.asarray(forces, np.float64), np.asarray(normals, np.float64)
    normal = np.sum(forces * normals, axis=-1)
    tangential = np.linalg.norm(forces - normal[..., None] * normals, axis=-1)
    return _usages(tangential, normal, mu)


def _usages(tangential, normal, mu) -> np.ndarray:
    """Tangential force within round-off (:data:`ROUND_OFF` of the force) counts as none
    where there is no friction to carry it."""
    available = np.asarray(mu, np.float64) * np.abs(normal)
    with np.errstate(divide="ignore", invalid="ignore"):
        usage = tangential / available
    some = tangential > ROUND_OFF * np.hypot(tangential, normal)
    return np.where(available > 0.0, usage, np.where(some, np.inf, 0.0))


def min_margins(usages, modes) -> np.ndarray:
    """(...,) ``1 -`` the largest friction usage among each step's holding (fixed or
    rolling) contacts; 1 at a step with none. ``usages`` and ``modes`` (..., n)."""
    holding = np.asarray(modes) != SLIDE
    worst = np.max(np.where(holding, usages, 0.0), axis=-1, initial=0.0)
    return 1.0 - worst
