"""reconfig.spatial.local_planner.joint_torque_maps, the refinement QP's torque rows:
by virtual work at the contact point (NumPy forward kinematics of the DH rows,
finite differences), for three DH arms joined as one tree, independently of the
kernel's Jacobian."""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np

import reconfig  # noqa: F401  (float64)
from reconfig.config import loading
from reconfig.spatial.local_planner import joint_torque_maps
from reconfig.spatial.robot_model import scene_robots
from tests.paths import EXAMPLES
from tests.spatial.test_spatial_arm import numpy_tip, random_arm


def test_torque_maps_are_the_contact_points_virtual_work():
    rng = np.random.default_rng(21)
    arms = [random_arm(rng) for _ in range(3)]
    scene = loading.load_scene(EXAMPLES / "spatial-sphere.toml")
    agents = tuple(
        dataclasses.replace(
            agent,
            base=tuple(map(float, arm.base)),
            dh=tuple(tuple(map(float, row)) for row in np.asarray(arm.dh)),
            tip_radius=float(arm.tip_radius),
        )
        for agent, arm in zip(scene.agents, arms, strict=True)
    )
    robots = scene_robots(dataclasses.replace(scene, agents=agents)).kernel
    q = rng.uniform(-np.pi, np.pi, (3, 6))
    normals = rng.normal(size=(3, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    maps = np.asarray(joint_torque_maps(robots, jnp.asarray(q.reshape(-1)), jnp.asarray(normals)))
    assert maps.shape == (3, 18, 3)
    eps = 1e-8
    for i, arm in enumerate(arms):
        force = rng.normal(size=3)
        tau = maps[i] @ force
        others = np.delete(np.arange(18), np.arange(6 * i, 6 * i + 6))
        assert np.all(tau[others] == 0.0)  # one arm's force loads only its own joints
        tau = tau[6 * i : 6 * i + 6]
        R0, p0 = numpy_tip(arm, q[i])
        local = R0.T @ (-float(arm.tip_radius) * normals[i])  # the contact, tip frame
        old = np.zeros(6)  # the force at the fingertip centre instead
        for j in range(6):
            dq = np.zeros(6)
            dq[j] = eps
            R, p = numpy_tip(arm, q[i] + dq)
            dp = p + R @ local - (p0 + R0 @ local)
            work = force @ dp / eps
            assert abs(tau[j] - work) <= 1e-6 * (abs(work) + np.linalg.norm(force) * 0.1)
            old[j] = force @ (p - p0) / eps
        assert np.max(np.abs(old - tau)) > 1e-4  # the moment about the centre counts
