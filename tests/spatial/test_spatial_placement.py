"""Spatial start placement (``reconfig.spatial.placement``): the arms touch their scene
contacts exactly, and each start can carry the object to its goal.

The carry is checked here apart from the placement's own look-ahead: finer poses (four
times as many), many more IK iterations per pose, the fingertip targets built in NumPy
from the start's forward kinematics."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import reconfig  # noqa: F401  (float64)
from kernels.lie import se3
from kernels.spatial import arm as spatial_arm
from kernels.spatial import contact as spatial_contact
from kernels.spatial import surfaces as ss
from reconfig.config import loading
from reconfig.spatial import model as sg
from reconfig.spatial import placement
from tests.paths import EXAMPLES

CARRY_POSES = 256  # four times the placement's own look-ahead
IK_ITERATIONS = 40


def _rotation(T) -> np.ndarray:
    return np.asarray(se3.quat_to_matrix(jnp.asarray(T[3:])))


@jax.jit
def _track_ik(arm, R_targets, p_targets, q_start):
    def step(q, target):
        R, p = target
        q, miss, turn = spatial_arm.inverse_kinematics(
            arm, R, p, q, IK_ITERATIONS, orientation_weight=0.05
        )
        return q, (q, miss, turn)

    return jax.lax.scan(step, q_start, (R_targets, p_targets))[1]


@pytest.mark.parametrize("name", ["spatial-ellipsoid.toml", "spatial-cylinder.toml"])
def test_every_start_carries_the_object_to_its_goal_within_reach_and_limits(name):
    # spatial-ellipsoid: choosing by the start's joint margin alone put agent b's wrist
    # where the quarter turn drives it through its singularity (|q5| 0.07 rad) into the
    # last joint's limit, 1.5 cm short of its fingertip pose.
    scene = loading.load_scene(EXAMPLES / name)
    contacts, q0 = placement.initial_state(scene)
    q0 = np.asarray(q0).reshape(len(scene.agents), -1)  # the DH arms' joints in turn
    arms = [
        spatial_arm.spatial_arm(a.base, a.dh, a.joint_limits, a.tip_radius, a.link_radius)
        for a in scene.agents
    ]
    surface = sg.object_surface(scene.object.shape)
    poses = sg.segment_poses(scene.object.start, scene.object.goal, CARRY_POSES)
    R_0, p_0 = _rotation(poses[0]), poses[0, :3]
    for i, agent in enumerate(scene.agents):
        arm = arms[i]
        # The start touches the contact: the fingertip pose of the contact state.
        state = jax.tree_util.tree_map(lambda x, i=i: x[i], contacts)
        finger = ss.Sphere(jnp.float64(agent.tip_radius))
        R_F, p_F = spatial_contact.finger_pose(
            finger, surface, state, jnp.asarray(R_0), jnp.asarray(p_0)
        )
        T = np.asarray(spatial_arm.frames(arm, jnp.asarray(q0[i]))[-1])
        np.testing.assert_allclose(T[:3, 3], np.asarray(p_F), atol=1e-7)
        np.testing.assert_allclose(T[:3, :3], np.asarray(R_F), atol=1e-7)
        # The fingertip fixed on the object, carried straight to the goal.
        R_in_object, p_in_object = R_0.T @ T[:3, :3], R_0.T @ (T[:3, 3] - p_0)
        R_targets = np.stack([_rotation(P) @ R_in_object for P in poses[1:]])
        p_targets = np.stack([P[:3] + _rotation(P) @ p_in_object for P in poses[1:]])
        q, miss, turn = (
            np.asarray(x)
            for x in _track_ik(arm, jnp.asarray(R_targets), jnp.asarray(p_targets), q0[i])
        )
        worst = float(np.max(miss + agent.tip_radius * turn))
        assert worst < 1e-6, f"agent {agent.name!r} misses its carried fingertip by {worst:.3g}"
        lower, upper = np.asarray(arm.lower), np.asarray(arm.upper)
        assert np.all(q >= lower) and np.all(q <= upper)
        steps = np.abs(np.diff(np.concatenate([q0[i][None], q]), axis=0))
        assert steps.max() < 0.1, f"agent {agent.name!r} jumps {steps.max():.3g} rad"
