"""Initial placement of spatial arms at their scene contacts.

Each agent's fingertip centre must sit at ``p + r_tip n``: the object's contact point
``p`` (the scene's chart-0 ``contact = [u, v]``) pushed out along the outward normal
``n``. The arm reaches it with its last link pointing into the object (the fingertip frame's z
axis along ``-n``), at one of :data:`APPROACH_ROLLS` roll angles about that axis, by
damped least squares from several starts (``kernels.spatial.arm.inverse_kinematics``),
keeping the solution with the widest joint-limit margin among those within
:data:`REACH_TOLERANCE`. The contact state
follows from it: ``u_f`` is the finger's own point that touches (direction ``-n`` in the
tip frame), ``psi`` the angle with ``C_f = C_o Q(psi)``. Both surfaces' coordinates are
re-charted away from chart poles.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from kernels.lie import se3
from kernels.spatial import arm as spatial_arm
from kernels.spatial import contact as spatial_contact
from kernels.spatial import surfaces as ss
from reconfig.config import scene as sc
from reconfig.errors import KinematicsError
from reconfig.spatial.model import object_surface, spatial_arms

REACH_TOLERANCE = 1e-7  # m, and rad of fingertip orientation
STARTS = 16
APPROACH_ROLLS = 8
IK_ITERATIONS = 60


@functools.partial(jax.jit, static_argnames=("iterations",))
def _reach(arm, rotations, target, starts, iterations):
    """IK from every start (S, L) to every fingertip rotation (A, 3, 3) at ``target``."""

    def one(R, q0):
        q, miss, turn = spatial_arm.inverse_kinematics(
            arm, R, target, q0, iterations, orientation_weight=0.05
        )
        return q, miss, turn

    per_start = jax.vmap(one, in_axes=(None, 0))
    return jax.vmap(per_start, in_axes=(0, None))(rotations, starts)


def approach_rotations(normal: np.ndarray, count: int = APPROACH_ROLLS) -> np.ndarray:
    """(count, 3, 3) fingertip rotations whose z axis (the last link's direction) points
    into the object (``-normal``), at ``count`` roll angles about it."""
    z = -np.asarray(normal, np.float64)
    helper = np.eye(3)[int(np.argmin(np.abs(z)))]
    x0 = np.cross(helper, z)
    x0 /= np.linalg.norm(x0)
    y0 = np.cross(z, x0)
    out = []
    for angle in np.linspace(0.0, 2 * np.pi, count, endpoint=False):
        x = np.cos(angle) * x0 + np.sin(angle) * y0
        out.append(np.stack([x, np.cross(z, x), z], axis=1))
    return np.stack(out)


def _finger_state(finger, surface, uv_o, chart_o, R_tip, R_O):
    """``(u_f, chart_f, psi)`` of a fingertip with world rotation ``R_tip`` touching the
    object (rotation ``R_O``) at ``uv_o``."""
    _, C_o = spatial_contact.contact_frame(surface, uv_o, chart_o)
    n = R_O @ C_o[:, 2]
    d = R_tip.T @ (-n) * finger.radius  # the touching finger point, tip frame
    best = None
    for chart in (0, 1):
        uv = ss.chart_coordinates(finger, d, chart)
        if best is None or abs(np.cos(uv[0])) > abs(np.cos(best[0][0])):
            best = (uv, chart)
    uv_f, chart_f = best
    _, C_f = spatial_contact.contact_frame(finger, uv_f, jnp.int32(chart_f))
    Q = (R_O @ C_o).T @ (R_tip @ C_f)
    psi = jnp.arctan2(-Q[0, 1], Q[0, 0])
    return uv_f, chart_f, psi


def initial_state(scene: sc.Scene, seed: int = 0):
    """``(contacts, q)``: the start's contact states (fields with a leading agent axis)
    and joint angles (n, L). Raises :class:`KinematicsError` naming an agent that cannot
    reach its contact."""
    surface = object_surface(scene.object.shape)
    arms = spatial_arms(scene)
    T = jnp.asarray(scene.object.start, jnp.float64)
    R_O = se3.quat_to_matrix(T[3:])
    rng = np.random.default_rng(seed)
    states, qs = [], []
    for i, agent in enumerate(scene.agents):
        arm = jax.tree_util.tree_map(lambda x, i=i: x[i], arms)
        uv_o, chart_o = jnp.asarray(agent.contact, jnp.float64), jnp.int32(0)
        uv_o, chart_o, _ = ss.recharted(surface, uv_o, chart_o, jnp.float64(0.0))
        p, C_o = spatial_contact.contact_frame(surface, uv_o, chart_o)
        target = T[:3] + R_O @ (p + agent.tip_radius * C_o[:, 2])
        lo, hi = np.asarray(arm.lower), np.asarray(arm.upper)
        starts = rng.uniform(lo, hi, (STARTS, lo.size))
        starts[0] = np.clip(0.0, lo, hi)
        rotations = approach_rotations(np.asarray(R_O @ C_o[:, 2]))
        q, miss, turn = (
            np.asarray(x).reshape(-1, *np.shape(x)[2:])
            for x in _reach(arm, jnp.asarray(rotations), target, jnp.asarray(starts), IK_ITERATIONS)
        )
        ok = (miss <= REACH_TOLERANCE) & (turn <= REACH_TOLERANCE)
        if not ok.any():
            raise KinematicsError(
                f"agents[{i}] ({agent.name!r}) cannot reach its initial contact {agent.contact}:"
                f" the fingertip centre {np.round(np.asarray(target), 4).tolist()} is "
                f"{miss.min():.3g} m out of reach within the joint limits with the fingertip "
                "pointing at the object; allowed: a contact the arm reaches"
            )
        margin = np.min(np.minimum(q - lo, hi - q), axis=1)
        best = int(np.argmax(np.where(ok, margin, -np.inf)))
        R_tip, _ = spatial_arm.tip_pose(arm, jnp.asarray(q[best]))
        finger = ss.Sphere(jnp.float64(agent.tip_radius))
        uv_f, chart_f, psi = _finger_state(finger, surface, uv_o, chart_o, R_tip, R_O)
        states.append(
            spatial_contact.ContactState(uv_f, uv_o, psi, jnp.int32(chart_f), jnp.int32(chart_o))
        )
        qs.append(q[best])
    contacts = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *states)
    return contacts, np.stack(qs)
