"""``reconfig check`` for spatial scenes: can the robots hold the object at its start?

Places every fingertip at its contact (``reconfig.spatial.placement``: an IK solution with the
fingertip pointing into the object, chosen to carry it to its goal), then checks the
start and goal poses against the obstacles, every body pair at the start (the planner's
distances, ``kernels.spatial.energy.body_distances``) against ``planner.clearance``, the
forces that hold the object against gravity in the exact friction cones
(``reconfig.spatial.forces``, every contact fixed) and the grasp's force-closure margin.
Every problem is named with the key it comes from.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np

from kernels.modes import FIXED
from kernels.spatial import energy as spatial_energy
from kernels.spatial import rollout as spatial_rollout
from reconfig.config import scene as sc
from reconfig.errors import KinematicsError
from reconfig.forces.contact_forces import ForceClosure
from reconfig.grasp_report import validate, verdict_lines
from reconfig.spatial import model as sg
from reconfig.spatial.forces import refine_spatial_forces, spatial_force_closure
from reconfig.spatial.mass_properties import mass_properties
from reconfig.spatial.placement import initial_state
from reconfig.spatial.robot_model import scene_robots
from reconfig.spatial.swept_collisions import step_distances


@dataclass
class GraspReport:
    """Everything ``reconfig check`` found about a spatial scene's start."""

    scene: sc.Scene
    q: np.ndarray | None
    """(J,) the robots' joint vector at the start (``reconfig.spatial.robot_model``), rad
    or m (None when an agent cannot reach)."""
    points: np.ndarray | None
    """(n, 3) world contact points at the start."""
    forces: np.ndarray | None
    """(n, 3) world forces that hold the object (None when none were found)."""
    start_clearance: float
    goal_clearance: float
    body_clearance: float
    closure: ForceClosure | None
    problems: list[str] = field(default_factory=list)

    @property
    def valid(self) -> bool:
        return not self.problems


@jax.jit
def _start_terms(segment, contacts, T):
    """Grasp matrix, contact frames and world contact points at ``T``."""
    G, frames = spatial_energy.step_grasp(segment, contacts, T)
    points = jax.vmap(lambda c: spatial_rollout.contact_in_world(segment.surface, c, T)[0])(
        contacts
    )
    return G, frames, points


def check_grasp(scene: sc.Scene) -> GraspReport:
    """Place the arms and check the start (see the module docstring)."""
    problems: list[str] = []
    obstacles = sg.obstacles(scene)
    points_object = jnp.asarray(sg.object_points(scene.object.shape))
    clearance = scene.planner.clearance

    def object_clearance(pose):
        return float(spatial_energy.object_clearance(obstacles, points_object, jnp.asarray(pose)))

    start_clearance = object_clearance(scene.object.start)
    goal_clearance = object_clearance(scene.object.goal)
    for key, value in (("start", start_clearance), ("goal", goal_clearance)):
        if value < clearance:
            problems.append(
                f"object.{key}: the object is {value:.4g} m from an obstacle; allowed: a pose "
                f"at least planner.clearance = {clearance:g} m from every obstacle"
            )
    try:
        contacts, q = initial_state(scene)
    except KinematicsError as e:
        problems.append(str(e))
        return GraspReport(
            scene, None, None, None, start_clearance, goal_clearance, float("nan"), None, problems
        )
    T = jnp.asarray(scene.object.start, jnp.float64)
    # The start held for a segment's steps: the body distances then run the executable
    # of the planner's judgement (a segment's shape), compiled once for both.
    held = scene.annealer.steps_per_segment + 1
    segment = sg.segment(scene, np.repeat(np.asarray(T)[None], held, axis=0))
    distances = step_distances(segment, np.repeat(np.asarray(q)[None], held, axis=0))[0]
    G, frames, points = (np.asarray(x) for x in _start_terms(segment, contacts, T))
    body_clearance = float(distances.min())
    if body_clearance < clearance:
        problems.append(
            f"agents: at the start two bodies (arms, fingertips, object, obstacles) are "
            f"{body_clearance:.4g} m apart; allowed: at least planner.clearance = {clearance:g} m"
        )
    n = len(scene.agents)
    mu = np.array([a.friction for a in scene.agents])
    w_ext = sg.external_wrenches(scene, np.asarray(T)[None])[0]
    f = scene.forces
    solution = refine_spatial_forces(
        G,
        w_ext,
        mu,
        np.full(n, FIXED),
        np.zeros((n, 2)),
        f.min_normal_force,
        f.max_normal_force,
        backend=f.solver,
    )
    forces = None
    if solution.solved:
        forces = np.einsum("nij,nj->ni", frames, solution.forces)
    else:
        problems.append(
            f"agents[].contact: the initial contacts cannot hold the object: {solution.reason}"
        )
    closure = spatial_force_closure(G, mu)
    return GraspReport(
        scene,
        q,
        points,
        forces,
        start_clearance,
        goal_clearance,
        body_clearance,
        closure,
        problems,
    )


def _approximation_lines(scene: sc.Scene) -> list[str]:
    """What ``reconfig check`` says of URDF collision geometry the planner approximates:
    meshes by their bounding capsules, boxes by rows of capsules that contain them
    (``reconfig.spatial.robot_model.box_capsules``)."""
    lines = []
    for robot in getattr(scene, "robots", ()):
        tree = robot.tree
        if tree.approximated:
            lines.append(
                f"  robot {robot.name!r}: mesh collisions checked as bounding capsules on "
                f"links {', '.join(tree.approximated)}"
            )
        boxes = sorted({tree.links[b.link] for b in tree.boxes})
        if boxes:
            lines.append(
                f"  robot {robot.name!r}: collision boxes checked as rows of capsules that "
                f"contain them on links {', '.join(boxes)}"
            )
    return lines


def object_mass_properties(scene: sc.Scene):
    """The object's mass, centre of mass and inertia from its shape (uniform density)."""
    name, dims = sg.shape_dims(scene.object.shape)
    return mass_properties(name, dims, scene.object.mass)


def validate_grasp(scene: sc.Scene) -> GraspReport:
    """:func:`check_grasp`, raising :class:`SceneError` with every problem."""
    return validate(check_grasp, scene)


def format_report(report: GraspReport) -> str:
    """The short text report that ``reconfig check`` prints."""
    scene = report.scene
    shape = type(scene.object.shape).__name__.lower()
    lines = [
        f"scene {scene.name!r} ({scene.source or 'in memory'}): spatial, {shape} of "
        f"{scene.object.mass:g} kg, {len(scene.agents)} agents, "
        f"{len(scene.environment.obstacles)} obstacles",
        f"  object clearance to obstacles: start {report.start_clearance:.4f} m, "
        f"goal {report.goal_clearance:.4f} m",
        f"  inertia about the centre of mass (object axes): diag "
        f"{np.round(np.diag(object_mass_properties(scene).inertia), 7).tolist()} kg m^2",
    ]
    if report.q is not None:
        lines.append(
            f"  smallest distance between bodies at the start: {report.body_clearance:.4f} m"
        )
        robots = scene_robots(scene)
        for entry, q in zip(robots.robots, robots.split(report.q), strict=True):
            if entry.from_urdf:
                tips = [a.name for a, r in zip(scene.agents, robots.agent_robot, strict=True)
                        if robots.robots[r] is entry]  # fmt: skip
                lines.append(
                    f"  robot {entry.name!r} ({len(entry.tree.joint_names)} joints, "
                    f"fingertips {', '.join(tips)}): q = {np.round(q, 3).tolist()}"
                )
            else:
                lines.append(f"  {entry.name}: q = {np.round(q, 3).tolist()} rad")
    lines += _approximation_lines(scene)
    if report.forces is not None:
        normal = [float(np.linalg.norm(f)) for f in report.forces]
        lines.append("  holding forces (exact cone): " + ", ".join(f"{x:.3f} N" for x in normal))
    if report.closure is not None:
        c = report.closure
        lines.append(
            f"  force closure: {'yes' if c.closed else 'no'} (rank {c.rank}, margin {c.margin:.3g})"
        )
    lines += verdict_lines(
        report.problems, "OK: the start is a valid grasp", "INVALID: {count} problem(s)"
    )
    return "\n".join(lines)
