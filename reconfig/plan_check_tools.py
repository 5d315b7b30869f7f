"""The dimension-free pieces of ``reconfig verify``'s per-world checks.

A world's checks (``reconfig.planar.plan_checks``, ``reconfig.spatial.plan_checks``) read
a plan's steps into arrays (:class:`PlanSteps`), compute each named check's residuals per
step and agent (:class:`Residual`, NaN where a check does not apply) and name them in
report order (:class:`CheckSpec`); ``reconfig.verify`` turns those into the report. The
checks whose residuals are the same in every world (joint steps, the last step at rest,
external wrench and equilibrium, friction, joint and torque limits, the collision
reports) are computed here from arrays the world supplies (its own geometry).

Conventions: per-step arrays are ``(N, ...)``, per-contact ones ``(N, n, ...)`` with the
contacts in the scene's agent order; motion arrays ``(N - 1, ...)`` belong to the motion
from step ``k`` to ``k + 1``. Units are SI (m, rad, N, N m).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from reconfig.config import scene as sc

# ------------------------------------------------------------------------ tolerances

POSE_TOLERANCE = 1e-9
"""m and rad: steps[0] against the scene's start; a solved plan's last step against its
goal (planar: the angle compared modulo 2 pi; spatial: the rotation angle)."""
START_CONTACT_TOLERANCE = 1e-6
"""m: a step-0 contact point against the object point of the agent's scene ``contact``."""
STEP_RELATIVE_TOLERANCE = 1e-6
"""Dimensionless: relative slack on ``planner.max_step_translation``,
``planner.max_step_rotation`` and ``planner.max_joint_step``."""
ON_OBJECT_TOLERANCE = 1e-6
"""m: |signed distance| of a contact point from the object's boundary (and its excess
beyond a cylinder's lateral band)."""
NORMAL_TOLERANCE = 1e-6
"""Dimensionless: |plan normal - the object's outward unit normal at the point|."""
REACH_TOLERANCE = 1e-4
"""m: the fingertip centre (forward kinematics of ``q``) against ``point + tip_radius
normal``; the planners' reach tolerance (``reconfig.planar.local_planner`` and
``reconfig.spatial.local_planner``, ``REACH_TOLERANCE``)."""
WRENCH_TOLERANCE = 1e-9
"""N and N m: the plan's external wrench against the one recomputed from the scene."""
EQUILIBRIUM_TOLERANCE = 1e-6
"""N (force balance) and N m (moment balance about the COM)."""
FORCE_TOLERANCE = 1e-6
"""N: friction law per mode, slip direction and normal-force bounds (the refinement QP
certifies its forces to ~1e-9 N)."""
JOINT_LIMIT_TOLERANCE = 1e-6
"""rad: excess of a joint angle over its limits."""
TORQUE_TOLERANCE = 1e-6
"""N m: excess of a joint torque over the agent's ``max_torque``."""
PENETRATION_TOLERANCE = 1e-6
"""m: overlap between two bodies (the planners' ``PENETRATION_TOLERANCE``)."""

STEP_BUCKET = 16
"""Per-step arrays are padded to a multiple of this many steps before the jitted kernels
(one compilation serves plans of similar lengths)."""

# ------------------------------------------------------------------------ named checks


@dataclass(frozen=True)
class CheckSpec:
    """A named check of the report: its tolerance and unit."""

    name: str
    tolerance: float | str
    """The tolerance, or the name of the planner setting it is (``"planner.NAME"``,
    times ``1 + STEP_RELATIVE_TOLERANCE``)."""
    unit: str


@dataclass(frozen=True)
class Residual:
    """One check's residuals over steps and agents (NaN: not applicable there)."""

    values: np.ndarray
    where: Callable[[tuple], str]
    """Where an entry is, from its index into ``values``, e.g. ``"step 3, agent 'a'"``."""


MOTION_CHECKS = (
    CheckSpec("start pose", POSE_TOLERANCE, "m | rad"),
    CheckSpec("start contacts", START_CONTACT_TOLERANCE, "m"),
    CheckSpec("goal pose", POSE_TOLERANCE, "m | rad"),
    CheckSpec("step translation", "planner.max_step_translation", "m"),
    CheckSpec("step rotation", "planner.max_step_rotation", "rad"),
    CheckSpec("joint step", "planner.max_joint_step", "rad"),
)
"""The first checks after "scene identity", in every world."""
CONTACT_CHECKS = (
    CheckSpec("contact on object", ON_OBJECT_TOLERANCE, "m"),
    CheckSpec("contact normal", NORMAL_TOLERANCE, "1"),
)
FINGERTIP_CHECK = CheckSpec("fingertip on contact", REACH_TOLERANCE, "m")
FORCE_CHECKS = (
    CheckSpec("last step at rest", 0.0, "contacts"),
    CheckSpec("external wrench", WRENCH_TOLERANCE, "N | N m"),
    CheckSpec("equilibrium", EQUILIBRIUM_TOLERANCE, "N | N m"),
    CheckSpec("normal force", FORCE_TOLERANCE, "N"),
    CheckSpec("friction (roll/fixed)", FORCE_TOLERANCE, "N"),
    CheckSpec("friction (slide)", FORCE_TOLERANCE, "N"),
    CheckSpec("slip direction", FORCE_TOLERANCE, "N"),
    CheckSpec("joint limits", JOINT_LIMIT_TOLERANCE, "rad"),
    CheckSpec("torque limits", TORQUE_TOLERANCE, "N m"),
)
"""The checks after the contact kinematics, in every world."""
COLLISION_CHECKS = (
    CheckSpec("collision: agent-agent", PENETRATION_TOLERANCE, "m"),
    CheckSpec("collision: agent-obstacle", PENETRATION_TOLERANCE, "m"),
    CheckSpec("collision: agent-object", PENETRATION_TOLERANCE, "m"),
    CheckSpec("collision: object-obstacle", PENETRATION_TOLERANCE, "m"),
)
"""The last checks, in every world."""


def resolve_tolerance(tolerance: float | str, scene: sc.Scene) -> float:
    """A :attr:`CheckSpec.tolerance`: a number, or a planner setting's name."""
    if isinstance(tolerance, str):
        value = getattr(scene.planner, tolerance.removeprefix("planner."))
        return value * (1 + STEP_RELATIVE_TOLERANCE)
    return tolerance


# ------------------------------------------------------------------------ plan arrays


@dataclass(frozen=True)
class PlanSteps:
    """A plan's steps as arrays (world frame), for a plan whose contacts list the scene's
    agents in order with their joint counts."""

    names: list[str]
    """The agents' names (scene order)."""
    N: int
    """Number of steps."""
    poses: np.ndarray
    """(N, pose) object poses."""
    wrenches: np.ndarray
    """(N, wrench) the plan's external wrenches."""
    points: np.ndarray
    """(N, n, d) contact points, m."""
    normals: np.ndarray
    """(N, n, d) contact normals (outward from the object)."""
    forces: np.ndarray
    """(N, n, d) contact forces on the object, N."""
    modes: np.ndarray
    """(N, n) contact modes ("fixed", "roll", "slide"), object dtype."""
    q: list[np.ndarray]
    """Per agent, (N, L) joint angles, rad ((N, 0) for a ``robot_tip`` agent, whose
    joints are its robot's)."""
    joints: np.ndarray | None = None
    """(N, J) a spatial plan's joint vector, every robot's joints
    (``reconfig.spatial.robot_model``); None until the spatial checks fill it."""

    @classmethod
    def from_plan(cls, plan: dict, scene: sc.Scene) -> PlanSteps:
        steps = plan["steps"]
        contacts = [s["contacts"] for s in steps]
        return cls(
            names=[a.name for a in scene.agents],
            N=len(steps),
            poses=np.array([s["object_pose"] for s in steps], np.float64),
            wrenches=np.array([s["external_wrench"] for s in steps], np.float64),
            points=np.array([[c["point"] for c in cs] for cs in contacts], np.float64),
            normals=np.array([[c["normal"] for c in cs] for cs in contacts], np.float64),
            forces=np.array([[c["force"] for c in cs] for cs in contacts], np.float64),
            modes=np.array([[c["mode"] for c in cs] for cs in contacts], dtype=object),
            q=[
                np.array([cs[i].get("q", []) for cs in contacts], np.float64).reshape(
                    len(steps), -1
                )
                for i in range(len(scene.agents))
            ],
        )


def pad_steps(x: np.ndarray) -> np.ndarray:
    """A per-step array (N, ...) padded to a multiple of STEP_BUCKET steps by repeating
    its last step, so plans of similar lengths share compiled kernels."""
    pad = -len(x) % STEP_BUCKET
    return np.concatenate([x, np.repeat(x[-1:], pad, axis=0)]) if pad else x


# ------------------------------------------------------------------------ where


def agent_where(names: Sequence[str], motion: bool) -> Callable[[tuple], str]:
    """Where an entry indexed ``(step, agent, ...)`` or ``(step,)`` is: ``"step k"``, or
    with ``motion`` ``"step k (to k + 1)"``, then the agent's name."""

    def where(index):
        k = int(index[0])
        step = f"step {k} (to {k + 1})" if motion else f"step {k}"
        if len(index) > 1:
            return f"{step}, agent {names[int(index[1])]!r}"
        return step

    return where


def agent_pairs(n: int) -> list[tuple[int, int]]:
    """The pairs ``(a, b)``, ``a < b``, of ``n`` agents."""
    return [(a, b) for a in range(n) for b in range(a + 1, n)]


# ------------------------------------------------------------------------ shared checks


def motion_residuals(
    steps: PlanSteps, translation: np.ndarray, rotation: np.ndarray
) -> dict[str, Residual]:
    """ "step translation" and "step rotation" from the object's per-motion translation
    (N - 1,) m and rotation angle (N - 1,) rad; "joint step": the largest joint angle
    change per motion and agent, rad."""
    in_motion = agent_where(steps.names, motion=True)
    joint_step = np.full((max(steps.N - 1, 0), len(steps.q)), np.nan)
    if steps.N > 1:
        for i, q_i in enumerate(steps.q):
            if q_i.shape[1]:  # a robot_tip agent has no joints of its own
                joint_step[:, i] = np.max(np.abs(np.diff(q_i, axis=0)), axis=1)
    return {
        "step translation": Residual(translation, in_motion),
        "step rotation": Residual(rotation, in_motion),
        "joint step": Residual(joint_step, in_motion),
    }


def rest_residual(steps: PlanSteps) -> dict[str, Residual]:
    """ "last step at rest": the number of last-step contacts whose mode is not "fixed"."""
    not_fixed = [name for name, m in zip(steps.names, steps.modes[-1], strict=True) if m != "fixed"]
    listed = f", not fixed: {', '.join(map(repr, not_fixed))}" if not_fixed else ""
    last = steps.N - 1
    return {
        "last step at rest": Residual(np.array([len(not_fixed)]), lambda _: f"step {last}{listed}")
    }


def wrench_residuals(
    steps: PlanSteps, expected: np.ndarray, moment_size: np.ndarray
) -> dict[str, Residual]:
    """ "external wrench": ``|plan's - expected|`` per step (``expected`` (N, wrench), the
    recomputed one, force components first); "equilibrium": the larger of ``|sum f +
    F_ext|`` and ``moment_size`` (N,), the size of the moment balance about the COM."""
    at_step = agent_where(steps.names, motion=False)
    force_sum = np.sum(steps.forces, axis=1) + expected[:, : steps.forces.shape[-1]]
    return {
        "external wrench": Residual(np.max(np.abs(steps.wrenches - expected), axis=1), at_step),
        "equilibrium": Residual(
            np.maximum(np.linalg.norm(force_sum, axis=1), moment_size), at_step
        ),
    }


def friction_residuals(
    steps: PlanSteps,
    scene: sc.Scene,
    f_n: np.ndarray,
    f_t_size: np.ndarray,
    slip_size: np.ndarray,
    along: np.ndarray,
    kinematics_tolerance: float,
) -> dict[str, Residual]:
    """ "normal force", "friction (roll/fixed)", "friction (slide)" and "slip direction"
    from the normal force ``f_n`` (N, n), the tangential force's size ``|f_t|`` (N, n),
    the slip of each contact per motion (size (N - 1, n), m) and ``along`` (N - 1, n),
    minus the tangential force along the slip (N); a sliding contact slips when its slip
    exceeds ``kinematics_tolerance``."""
    at_step = agent_where(steps.names, motion=False)
    mu = np.array([a.friction for a in scene.agents])[None]
    fs = scene.forces
    cone = f_t_size + mu * f_n
    sliding = steps.modes == "slide"
    slipping = sliding[:-1] & (slip_size > kinematics_tolerance)
    return {
        "normal force": Residual(
            np.maximum(fs.min_normal_force + f_n, -f_n - fs.max_normal_force), at_step
        ),
        "friction (roll/fixed)": Residual(np.where(sliding, np.nan, cone), at_step),
        "friction (slide)": Residual(np.where(sliding, np.abs(cone), np.nan), at_step),
        "slip direction": Residual(
            np.where(slipping, along, np.nan), agent_where(steps.names, motion=True)
        ),
    }


def limit_residuals(
    steps: PlanSteps, scene: sc.Scene, torques: Sequence[np.ndarray]
) -> dict[str, Residual]:
    """ "joint limits": the excess of ``q`` over ``joint_limits``, rad; "torque limits":
    with ``forces.torque_limits``, ``|torque| - max_torque`` for the agents that have one,
    N m (``torques``: per agent (N, L), the joint torques of its contact force)."""
    at_step = agent_where(steps.names, motion=False)
    limit_excess = np.full((steps.N, len(steps.q)), np.nan)
    torque_excess = np.full((steps.N, len(steps.q)), np.nan)
    for i, (agent, q_i) in enumerate(zip(scene.agents, steps.q, strict=True)):
        limits = np.asarray(agent.joint_limits, np.float64)
        excess = np.maximum(limits[:, 0] - q_i, q_i - limits[:, 1])
        limit_excess[:, i] = np.max(excess, axis=1)
        if scene.forces.torque_limits and agent.max_torque is not None:
            over = np.abs(torques[i]) - np.asarray(agent.max_torque, np.float64)
            torque_excess[:, i] = np.max(over, axis=1)
    return {
        "joint limits": Residual(limit_excess, at_step),
        "torque limits": Residual(torque_excess, at_step),
    }


def collision_residuals(
    steps: PlanSteps,
    agent_agent: np.ndarray,
    agent_obstacle: np.ndarray,
    agent_object: np.ndarray,
    object_obstacle: np.ndarray,
) -> dict[str, Residual]:
    """The four collision checks from their penetrations (the clearance missed, m):
    ``agent_agent`` (N, pairs of :func:`agent_pairs`), ``agent_obstacle`` (N, n, M),
    ``agent_object`` (N, n) and ``object_obstacle`` (N, M)."""
    names = steps.names
    pairs = agent_pairs(len(names))

    def pair_where(index):
        a, b = pairs[int(index[1])]
        return f"step {int(index[0])}, agents {names[a]!r} and {names[b]!r}"

    def obstacle_where(index):
        k, i, m = (int(x) for x in index)
        return f"step {k}, agent {names[i]!r}, obstacle {m}"

    return {
        "collision: agent-agent": Residual(agent_agent, pair_where),
        "collision: agent-obstacle": Residual(agent_obstacle, obstacle_where),
        "collision: agent-object": Residual(agent_object, agent_where(names, motion=False)),
        "collision: object-obstacle": Residual(
            object_obstacle, lambda index: f"step {int(index[0])}, obstacle {int(index[1])}"
        ),
    }
