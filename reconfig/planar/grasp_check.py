"""Is the scene's start a valid grasp? The checks behind ``reconfig check`` and the
geometric part of scene validation (FORMATS.md: start or goal in collision, an agent
that cannot reach its initial contact, initial contacts that cannot hold the object).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import combinations

import jax
import jax.numpy as jnp
import numpy as np

from kernels.lie import se2
from kernels.modes import FIXED
from kernels.planar import collision as planar_collision
from kernels.planar import contact as planar_contact
from reconfig.config import scene as sc
from reconfig.forces import contact_forces as force_solver
from reconfig.grasp_report import validate, verdict_lines
from reconfig.planar import model as geometry
from reconfig.planar import scene as ps
from reconfig.planar.placement import AgentPlacement, place_agents

FRICTION_MARGINS = jax.vmap(planar_contact.friction_margin)
SHAPE_NAMES = {ps.Disc: "disc", ps.Ellipse: "ellipse", ps.RoundedPolygon: "rounded polygon"}


@dataclass(frozen=True)
class HoldingForces:
    """Contact forces that hold the object against one external wrench."""

    label: str
    w_ext: np.ndarray
    """(3,) external wrench on the object about its COM, world frame, N and N m."""
    solution: force_solver.ForceSolution


@dataclass(frozen=True)
class GraspReport:
    """Everything ``reconfig check`` found about a scene's start."""

    scene: sc.Scene
    placements: list[AgentPlacement]
    start_clearance: float
    """m: signed distance of the object at start to the nearest obstacle (inf: none)."""
    goal_clearance: float
    agent_pair_clearance: dict[tuple[str, str], float]
    """m: smallest distance between two agents' links and fingertips."""
    holding: list[HoldingForces]
    closure: force_solver.ForceClosure | None
    problems: list[str] = field(default_factory=list)
    """One message per reason the start is not a valid grasp (empty when valid)."""

    @property
    def valid(self) -> bool:
        return not self.problems


def _object_obstacle_clearance(shape, pose, obstacles) -> float:
    if not obstacles:
        return float("inf")
    T = jnp.asarray(pose, jnp.float64)
    return min(
        float(geometry.evaluate(planar_collision.shape_polygon_distance, shape, T, jnp.asarray(v)))
        for v in obstacles
    )


def _agent_bodies(placement: AgentPlacement, agent: ps.PlanarArmSpec):
    """Capsules ``(a, b, radius)`` of an agent's links and its fingertip disc."""
    joints = placement.joints
    bodies = [(joints[i], joints[i + 1], agent.link_radius) for i in range(len(joints) - 1)]
    bodies.append((joints[-1], joints[-1], agent.tip_radius))
    return bodies


def _pair_clearance(bodies_a, bodies_b) -> float:
    distance = planar_collision.capsule_capsule_distance
    return min(
        float(geometry.evaluate(distance, a0, a1, ra, b0, b1, rb))
        for a0, a1, ra in bodies_a
        for b0, b1, rb in bodies_b
    )


def _initial_twist(scene: sc.Scene, com_object: np.ndarray) -> np.ndarray:
    """The object's COM twist ``(v_x, v_y, omega)`` at the start of the straight screw
    to the goal (direction only matters), world frame."""
    start = jnp.asarray(scene.object.start, jnp.float64)
    goal = np.asarray(scene.object.goal, np.float64)
    goal[2] = scene.object.start[2] + float(se2.wrap_angle(goal[2] - scene.object.start[2]))
    goal = jnp.asarray(goal)
    h = 1e-6
    poses = [geometry.evaluate(se2.interpolate, start, goal, f) for f in (0.0, h)]
    coms = [geometry.com_world(p, com_object) for p in poses]
    return np.concatenate([(coms[1] - coms[0]) / h, [(poses[1][2] - poses[0][2]) / h]])


def holding_wrenches(scene: sc.Scene, mass: geometry.MassProperties):
    """External wrenches the initial grasp must resist, with a label each.

    Always gravity (zero on a table); with support friction, also the table's friction
    on the object as it starts moving toward the goal (MODEL.md §5).
    """
    gravity = geometry.evaluate(
        planar_contact.gravity_wrench,
        jnp.asarray(mass.mass),
        jnp.asarray(scene.environment.gravity, jnp.float64),
    )
    wrenches = [("at rest", gravity)]
    mu_support = scene.environment.support_friction
    start, goal = np.asarray(scene.object.start), np.asarray(scene.object.goal)
    if mu_support > 0 and not np.allclose(start, goal):
        twist = _initial_twist(scene, mass.com_object)
        table = geometry.evaluate(
            planar_contact.support_friction_wrench,
            jnp.asarray(twist),
            mass.mass,
            mu_support,
            mass.mean_distance,
        )
        wrenches.append(("starting toward the goal (table friction)", gravity + table))
    return wrenches


def check_grasp(scene: sc.Scene) -> GraspReport:
    """Place every agent, check collisions and find forces that hold the object."""
    shape = geometry.object_shape(scene.object.shape)
    mass = geometry.mass_properties(scene.object)
    obstacles = geometry.obstacle_polygons(scene.environment)
    start = np.asarray(scene.object.start, np.float64)
    problems: list[str] = []

    start_clearance = _object_obstacle_clearance(shape, start, obstacles)
    goal_clearance = _object_obstacle_clearance(shape, scene.object.goal, obstacles)
    if start_clearance < 0:
        problems.append(
            f"object.start: the object overlaps an obstacle by {-start_clearance:.4g} m; "
            "move the start or the obstacle"
        )
    if goal_clearance < 0:
        problems.append(
            f"object.goal: the object overlaps an obstacle by {-goal_clearance:.4g} m; "
            "move the goal or the obstacle"
        )

    placements = place_agents(scene)
    for i, (agent, placement) in enumerate(zip(scene.agents, placements, strict=True)):
        key = f"agents[{i}].contact"
        if placement.reach_error > 1e-6:
            problems.append(
                f"{key}: agent {agent.name!r} cannot reach its initial contact (misses the "
                f"fingertip position by {placement.reach_error:.4g} m); move its base or the "
                "contact"
            )
        elif placement.joint_limit_excess > 0:
            problems.append(
                f"{key}: agent {agent.name!r} reaches its initial contact only outside its "
                f"joint limits (by {placement.joint_limit_excess:.4g} rad); widen "
                f"agents[{i}].joint_limits or move the contact"
            )
        elif placement.clearance <= 0:
            problems.append(
                f"{key}: every configuration of agent {agent.name!r} that reaches its initial "
                f"contact collides with the object or an obstacle (by "
                f"{-placement.clearance:.4g} m)"
            )

    bodies = [_agent_bodies(p, a) for p, a in zip(placements, scene.agents, strict=True)]
    pair_clearance = {}
    for (i, a), (j, b) in combinations(enumerate(scene.agents), 2):
        d = _pair_clearance(bodies[i], bodies[j])
        pair_clearance[(a.name, b.name)] = d
        if d < 0:
            problems.append(
                f"agents[{i}], agents[{j}]: agents {a.name!r} and {b.name!r} collide at the "
                f"start (overlap {-d:.4g} m)"
            )

    com = geometry.com_world(start, mass.com_object)
    points = np.stack([p.contact_point for p in placements]) - com
    normals = np.stack([p.normal for p in placements])
    G = geometry.evaluate(planar_contact.grasp_matrix, jnp.asarray(points), jnp.asarray(normals))
    mu = np.array([a.friction for a in scene.agents])
    n = len(scene.agents)
    modes = np.full(n, FIXED)
    slip = np.ones(n)
    f = scene.forces
    qp = force_solver.ContactForceQP(n, f.eps_abs)
    holding = []
    for label, w_ext in holding_wrenches(scene, mass):
        solution = qp.solve(G, w_ext, mu, modes, slip, f.min_normal_force, f.max_normal_force)
        holding.append(HoldingForces(label, w_ext, solution))
        if not solution.solved:
            problems.append(
                f"agents[*].contact: the initial contacts cannot hold the object {label} "
                f"with normal forces in [{f.min_normal_force}, {f.max_normal_force}] N: "
                f"{solution.message}; move the contacts or raise forces.max_normal_force"
            )
    closure = force_solver.force_closure(G, mu)
    return GraspReport(
        scene,
        placements,
        start_clearance,
        goal_clearance,
        pair_clearance,
        holding,
        closure,
        problems,
    )


def validate_grasp(scene: sc.Scene) -> GraspReport:
    """:func:`check_grasp`, raising :class:`SceneError` with every problem found."""
    return validate(check_grasp, scene)


def format_report(report: GraspReport) -> str:
    """The short text report that ``reconfig check`` prints."""
    scene = report.scene
    obj = scene.object
    lines = [
        f"scene {scene.name!r} ({scene.source or 'in memory'}): planar, "
        f"{SHAPE_NAMES[type(obj.shape)]} of {obj.mass:g} kg, {len(scene.agents)} agents",
    ]
    if scene.environment.obstacles:
        lines.append(
            f"  object clearance to obstacles: start {report.start_clearance:.4f} m, "
            f"goal {report.goal_clearance:.4f} m"
        )
    lines.append("  agent        reach   q (rad)                    limit margin  clearance")
    for agent, p in zip(scene.agents, report.placements, strict=True):
        reach = "ok" if p.reached and p.clearance > 0 else "NO"
        q = "[" + ", ".join(f"{x:+.3f}" for x in p.q) + "]"
        lines.append(
            f"  {agent.name:<12} {reach:<7} {q:<26} "
            f"{p.joint_limit_margin:>8.3f} rad  {p.clearance:>7.4f} m"
        )
    if report.agent_pair_clearance:
        (a, b), d = min(report.agent_pair_clearance.items(), key=lambda kv: kv[1])
        lines.append(f"  closest agents: {a} and {b}, {d:.4f} m apart")
    for h in report.holding:
        s = h.solution
        w = ", ".join(f"{x:+.3f}" for x in h.w_ext)
        if s.solved:
            normals = ", ".join(f"{-fn:.3f}" for fn in s.forces[:, 1])
            mu = np.array([a.friction for a in scene.agents])
            margins = geometry.evaluate(FRICTION_MARGINS, jnp.asarray(s.forces), jnp.asarray(mu))
            lines.append(
                f"  holding {h.label} (w_ext [{w}]): normal forces [{normals}] N, "
                f"smallest friction margin {max(min(margins), 0.0):.3f} N, "
                f"residual {s.equilibrium_residual:.1e}"
            )
        else:
            lines.append(f"  holding {h.label} (w_ext [{w}]): {s.status}: {s.message}")
    if report.closure is not None:
        c = report.closure
        verdict = "force closure" if c.closed else "NOT force closure"
        lines.append(
            f"  grasp matrix rank {c.rank}, force-closure margin {c.margin:.4f}: {verdict}"
        )
    lines += verdict_lines(
        report.problems,
        "valid grasp: every agent reaches its contact and the contacts hold the object",
        "NOT a valid grasp ({count} problem(s)):",
    )
    return "\n".join(lines)
