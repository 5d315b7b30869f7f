"""A segment's refined contact forces, both worlds: :class:`SegmentForces` holds one
solution per step of a segment (planar :class:`~reconfig.forces.contact_forces.ForceSolution`
or spatial :class:`~reconfig.forces.cone_qp.ConeSolution` steps), says whether all are
solved and names the first step that is not. Forces in contact frames, on the object, N.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["SegmentForces"]


@dataclass(frozen=True)
class SegmentForces:
    """Refined contact forces at every step of a segment."""

    status: str
    """"solved" when every step is; else the status of the first step that is not
    ("infeasible" or "failed", see :class:`reconfig.forces.contact_forces.ForceSolution`)."""
    reason: str
    """"" when solved; else which step failed first and why."""
    steps: tuple
    """One solution per step (every step is solved, even after a failure)."""
    first_failure: int | None
    """Index of the first step that is not solved (None when all are)."""

    @classmethod
    def from_steps(cls, solutions: Sequence, why: Callable) -> SegmentForces:
        """The segment's result from its steps' solutions: solved when all are, else the
        status of the first that is not, and a reason naming it (``why(solution)``)."""
        failures = [k for k, s in enumerate(solutions) if not s.solved]
        if not failures:
            return cls("solved", "", tuple(solutions), None)
        first = failures[0]
        bad = solutions[first]
        reason = (
            f"step {first} of {len(solutions)} (0-based; {len(failures)} step(s) not solved) "
            f"is {bad.status}: {why(bad)}"
        )
        return cls(bad.status, reason, tuple(solutions), first)

    def _each(self, attribute: str) -> np.ndarray:
        """(K+1,) ``attribute`` of every step's solution."""
        return np.array([getattr(s, attribute) for s in self.steps])

    @property
    def solved(self) -> bool:
        return self.status == "solved"

    @property
    def forces(self) -> np.ndarray:
        """(K+1, n, 2) planar ``(f_t, f_n)`` or (K+1, n, 3) spatial ``(f_x, f_y, f_z)``
        per step and contact, N (object contact frames)."""
        return np.stack([s.forces for s in self.steps])

    @property
    def statuses(self) -> tuple[str, ...]:
        return tuple(s.status for s in self.steps)

    @property
    def equilibrium_residuals(self) -> np.ndarray:
        """(K+1,) |G f + w_ext| per step, N (and N m)."""
        return self._each("equilibrium_residual")

    @property
    def friction_violations(self) -> np.ndarray:
        """(K+1,) worst friction-law or normal-bound violation per step, N."""
        return self._each("friction_violation")

    @property
    def torque_violations(self) -> np.ndarray:
        """(K+1,) worst joint-torque excess per step, N m (0 without limits)."""
        return self._each("torque_violation")

    @property
    def margins(self) -> np.ndarray:
        """(K+1,) the common friction margin each step's forces were solved at (the
        holding contacts use at most ``1 - margin`` of their friction)."""
        return self._each("margin")

    @property
    def solve_times_s(self) -> np.ndarray:
        """(K+1,) wall time of each step's solve, s."""
        return self._each("solve_time_s")

    @property
    def solvers(self) -> tuple[str, ...]:
        """Which solver produced each step's forces."""
        return tuple(s.solver for s in self.steps)
