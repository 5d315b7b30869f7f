"""Placing each agent at its initial contact: inverse kinematics with a free fingertip
orientation.

A disc fingertip touches the object the same way whatever its orientation, so the
initial configuration chooses it: among candidate orientations (and, for a 3R arm,
both elbow branches) keep the reachable, within-limits, collision-free configuration
with the largest joint-limit margin and clearance.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from kernels.planar import arm as planar_arm
from kernels.planar import collision as planar_collision
from kernels.planar import contact as planar_contact
from kernels.planar import shapes as planar_shapes
from reconfig.config import scene as sc
from reconfig.planar import model as geometry
from reconfig.planar import scene as planar_scene

ORIENTATION_SAMPLES = 96
REACH_TOLERANCE = 1e-6  # m, IK position residual accepted as reached
# References that steer the closed-form 3R solver to each elbow branch.
_BRANCH_REFERENCES = ((0.0, 1.5, 0.0), (0.0, -1.5, 0.0))


@dataclass(frozen=True)
class AgentPlacement:
    """One agent at its initial contact (world frame)."""

    name: str
    q: np.ndarray
    """(L,) joint angles, rad."""
    joints: np.ndarray
    """(L+1, 2) base origin, joints and fingertip centre, m."""
    contact_point: np.ndarray
    """(2,) contact point on the object, m."""
    normal: np.ndarray
    """(2,) object's outward normal at the contact."""
    tangent: np.ndarray
    """(2,) object's tangent at the contact (counter-clockwise)."""
    tip_centre: np.ndarray
    """(2,) where the fingertip centre must be, m."""
    reach_error: float
    """m: distance by which the best configuration misses the fingertip target."""
    joint_limit_excess: float
    """rad: worst excess over a joint limit (0 within limits)."""
    joint_limit_margin: float
    """rad: smallest distance of a joint to its nearer limit (< 0 outside)."""
    clearance: float
    """m: smallest signed distance of the links to the object and obstacles (< 0: collision)."""

    @property
    def reached(self) -> bool:
        return self.reach_error <= REACH_TOLERANCE and self.joint_limit_excess <= 0.0


def _candidate_configurations(arm: planar_arm.PlanarArm, centre: jnp.ndarray) -> jnp.ndarray:
    """(C, L) IK solutions for fingertip orientations around the circle."""
    phis = jnp.linspace(-jnp.pi, jnp.pi, ORIENTATION_SAMPLES, endpoint=False)
    links = arm.links.shape[0]

    def solve(phi, reference):
        target = jnp.concatenate([centre, phi[None]])
        return planar_arm.inverse_kinematics(arm, target, reference)[0]

    if links == 3:
        references = jnp.asarray(_BRANCH_REFERENCES, centre.dtype)
    else:
        # Seeds for the numerical solver: straight, and bent both ways.
        references = jnp.stack(
            [jnp.zeros(links), jnp.full(links, 0.6), jnp.full(links, -0.6)]
        ).astype(centre.dtype)
    grid = jax.vmap(lambda ref: jax.vmap(lambda phi: solve(phi, ref))(phis))(references)
    return grid.reshape(-1, links)


def _score(arm, q, centre, shape, T_world_object, obstacles):
    """Reach error, limit excess, limit margin and clearance of one configuration."""
    joints, _ = planar_arm.forward_kinematics(arm, q)
    reach = jnp.linalg.norm(joints[-1] - centre)
    excess = jnp.max(planar_arm.joint_limit_excess(arm, q))
    margin = jnp.min(planar_arm.joint_limit_margin(arm, q))
    segments = planar_arm.clearance_segments(arm, q)
    to_object = jax.vmap(
        lambda seg: planar_collision.capsule_shape_distance(
            shape, T_world_object, seg[0], seg[1], arm.link_radius
        )
    )(segments)
    clearance = jnp.min(to_object)
    for vertices in obstacles:
        to_obstacle = jax.vmap(
            lambda seg, v=vertices: planar_collision.capsule_polygon_distance(
                v, seg[0], seg[1], arm.link_radius
            )
        )(segments)
        tip = planar_collision.capsule_polygon_distance(
            vertices, joints[-1], joints[-1], arm.tip_radius
        )
        clearance = jnp.minimum(clearance, jnp.minimum(jnp.min(to_obstacle), tip))
    return reach, excess, margin, clearance


_score_batch = jax.jit(jax.vmap(_score, in_axes=(None, 0, None, None, None, None)))
_candidates = jax.jit(_candidate_configurations)


def place_agent(
    agent: planar_scene.PlanarArmSpec,
    shape: planar_shapes.Shape,
    T_world_object: np.ndarray,
    obstacles: list[np.ndarray],
) -> AgentPlacement:
    """Best initial configuration of one agent touching the object at ``agent.contact``."""
    arm = geometry.arm_model(agent)
    T = jnp.asarray(T_world_object, jnp.float64)
    point, normal, tangent = geometry.contact_frame(
        T, shape, jnp.asarray(agent.contact, jnp.float64)
    )
    centre = point + agent.tip_radius * normal
    candidates = _candidates(arm, jnp.asarray(centre))
    obstacle_arrays = tuple(jnp.asarray(v) for v in obstacles)
    reach, excess, margin, clearance = geometry.to_numpy(
        _score_batch(arm, candidates, jnp.asarray(centre), shape, T, obstacle_arrays)
    )
    valid = (reach <= REACH_TOLERANCE) & (excess <= 0.0) & (clearance > 0.0)
    # Prefer valid configurations; among them the largest margin to limits and bodies.
    score = np.where(valid, np.minimum(margin, 10.0 * clearance), -np.inf)
    if not valid.any():
        # Report the configuration that comes closest: smallest reach error, then excess.
        score = -(reach + excess + np.maximum(-clearance, 0.0))
    best = int(np.argmax(score))
    q = np.asarray(candidates[best])
    joints, _ = geometry.forward_kinematics(arm, q)
    return AgentPlacement(
        name=agent.name,
        q=q,
        joints=joints,
        contact_point=point,
        normal=normal,
        tangent=tangent,
        tip_centre=centre,
        reach_error=float(reach[best]),
        joint_limit_excess=float(excess[best]),
        joint_limit_margin=float(margin[best]),
        clearance=float(clearance[best]),
    )


def place_agents(scene: sc.Scene, pose: np.ndarray | None = None) -> list[AgentPlacement]:
    """Every agent placed at its initial contact with the object at ``pose`` (default:
    the scene's start)."""
    shape = geometry.object_shape(scene.object.shape)
    T = np.asarray(scene.object.start if pose is None else pose, np.float64)
    obstacles = geometry.obstacle_polygons(scene.environment)
    return [place_agent(agent, shape, T, obstacles) for agent in scene.agents]


def initial_state(scene: sc.Scene, placements: list[AgentPlacement] | None = None):
    """The rollout's start: contact states (fields (n,)) and joint angles (n, L).

    Each contact starts at the agent's scene contact; its fingertip orientation relative
    to the object is that of the placed arm (base angle plus the joint angles).
    """
    if placements is None:
        placements = place_agents(scene)
    theta = scene.object.start[2]
    contacts = planar_contact.ContactState(
        jnp.asarray([a.contact for a in scene.agents], jnp.float64),
        jnp.asarray(
            [
                a.base[2] + float(np.sum(p.q)) - theta
                for a, p in zip(scene.agents, placements, strict=True)
            ],
            jnp.float64,
        ),
    )
    return contacts, jnp.asarray(np.stack([p.q for p in placements]))
