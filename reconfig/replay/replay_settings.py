"""The replay's settings: simulated time, controller gains, overrides and thresholds."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from reconfig.errors import ReconfigError


@dataclass(frozen=True)
class ReplaySettings:
    """How a plan is replayed and judged (SI units)."""

    timestep: float = 1e-3
    """s. MuJoCo's integration step."""
    step_time: float = 0.1
    """s simulated per plan step (targets interpolated linearly over it: quasi-static), or
    longer where a fingertip would move faster than ``max_tip_speed``."""
    max_tip_speed: float = 0.05
    """m/s. Fastest a fingertip target moves: a step whose largest fingertip displacement
    is ``d`` m lasts ``max(step_time, d / max_tip_speed)`` s (a plan's slide of 3 cm in
    one step would otherwise start at 0.3 m/s and strike the object)."""
    settle_time: float = 0.3
    """s at the start grasp, squeezed, before the first motion."""
    mu: float | None = None
    """Override of every fingertip's friction coefficient (None: each agent's own)."""
    squeeze_scale: float = 1.0
    """Factor on the planned normal forces (0: no squeeze; the tangential part stays)."""
    max_position_error: float = 0.005
    """m. Verdict threshold on the worst and final object position errors."""
    max_rotation_error: float = 0.05
    """rad. Verdict threshold on the worst and final object rotation errors."""
    drop_position_error: float = 0.05
    """m. An object this far from the plan is dropped (the replay stops)."""
    drop_rotation_error: float = 0.5
    """rad. An object turned this far from the plan is dropped."""
    tip_mass: float = 0.1
    """kg. Mass of each simulated fingertip body (its weight is compensated)."""
    tip_inertia: float = 1e-3
    """kg m^2. Rotational inertia of each fingertip body (about every axis)."""
    tangential_stiffness: float = 2e4
    """N/m. Position tracking of the fingertip centre across the planned normal."""
    normal_stiffness: float = 100.0
    """N/m. Weak spring along the normal about the planned centre (force control)."""
    rotation_stiffness: float = 40.0
    """N m/rad. Orientation tracking of the fingertip (rolling kinematics)."""
    contact_timeconst: float = 0.002
    """s. ``solref`` time constant of the fingertip and obstacle contacts (stiff: at least
    2 timesteps)."""
    support_timeconst: float = 0.015
    """s. ``solref`` time constant of a planar object's foot on its table (at least 2
    timesteps). The foot is one contact carrying the whole weight; sliding, MuJoCo's
    soft cone pushes it off the table, and at 2 timesteps it chatters (lifts off every
    few steps, the table's friction comes and goes, the object hops at about 5 mm/s
    against the fingertips' friction). 0.015 s keeps it down at the plans' speeds with
    ``step_time`` 0.1 s; much faster replays need it softer (tests/replay/
    test_table_support.py measures it)."""
    noslip_iterations: int = 20
    """MuJoCo's noslip post-solve (0: off): removes the soft friction model's creep of
    sticking contacts (a steady slip under a sustained tangential load that the plan's
    fixed and rolling contacts do not have)."""
    impratio: float = 10.0
    """MuJoCo's frictional-to-normal impedance ratio (elliptic cones; > 1 limits creep)."""
    planar_thickness: float = 0.02
    """m. Thickness of a planar object extruded into a prism."""
    obstacle_friction: float = 0.5
    """Friction of the object on obstacles (the scene has none; contact means failure)."""

    def __post_init__(self) -> None:
        problems = []
        positive = (
            "timestep",
            "step_time",
            "max_tip_speed",
            "max_position_error",
            "max_rotation_error",
            "drop_position_error",
            "drop_rotation_error",
            "tip_mass",
            "tip_inertia",
            "tangential_stiffness",
            "rotation_stiffness",
            "contact_timeconst",
            "support_timeconst",
            "impratio",
            "planar_thickness",
        )
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                problems.append(f"{name}: got {value!r}; allowed: a finite number > 0")
        for name in ("settle_time", "squeeze_scale", "normal_stiffness", "obstacle_friction"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                problems.append(f"{name}: got {value!r}; allowed: a finite number >= 0")
        if not (isinstance(self.noslip_iterations, int) and self.noslip_iterations >= 0):
            problems.append(
                f"noslip_iterations: got {self.noslip_iterations!r}; allowed: an integer >= 0"
            )
        if self.mu is not None and not (math.isfinite(self.mu) and self.mu > 0):
            problems.append(f"mu: got {self.mu!r}; allowed: a finite number > 0, or none")
        for name in ("contact_timeconst", "support_timeconst"):
            value = getattr(self, name)
            if isinstance(value, (int, float)) and value < 2 * self.timestep:
                problems.append(
                    f"{name}: got {value!r} s; allowed: at least two timesteps "
                    f"({2 * self.timestep:g} s)"
                )
        if problems:
            raise ReconfigError("replay settings: " + "; ".join(problems))

    def as_dict(self) -> dict:
        return asdict(self)
