"""The chain-minor body distances (``kernels.spatial.chain``) against the readable ones
that define them (``kernels.spatial.energy.body_distances``, vmapped over states and
chains): the same entries in the same order, equal to rounding in float64, on the
examples' robots, objects and obstacles (a mesh pillar's grid, the table box, a sphere's
closed forms, the searches against an ellipsoid and a cylinder) at joint values spread
far enough to put bodies into each other; and the chain-minor forward kinematics against
``kernels.spatial.robots.link_poses``."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import reconfig  # noqa: F401  (float64)
from kernels.spatial import energy as spatial_energy
from kernels.spatial import robots as kr
from kernels.spatial.chain import distances as chain_distances
from kernels.spatial.chain import forward_kinematics as fk
from reconfig.config import loading
from reconfig.spatial import model as sg
from reconfig.spatial.placement import initial_state
from tests.paths import ROOT

CHAINS, STEPS = 5, 3


def _segment_and_joints(example: str, spread: float):
    scene = loading.load_scene(ROOT / "examples" / f"{example}.toml")
    _, q_start = initial_state(scene)
    start = np.asarray(scene.object.start, float)
    target = start.copy()
    target[0] += 0.02
    segment = sg.segment(scene, sg.segment_poses(start, target, STEPS))
    rng = np.random.default_rng(3)
    q_start = np.asarray(q_start)
    q = q_start[None, None] + rng.normal(0.0, spread, (CHAINS, STEPS + 1, len(q_start)))
    return segment, jnp.asarray(q)


@pytest.mark.parametrize(
    "example",
    # the sphere's closed forms compile the pair again: run by .ci/run's slow pass
    [pytest.param("spatial-sphere", marks=pytest.mark.slow), "spatial-cylinder"],
)
def test_chain_minor_distances_equal_the_readable_ones(example):
    segment, q = _segment_and_joints(example, spread=0.8)

    def readable(qs):
        return jax.vmap(lambda T, qk: spatial_energy.body_distances(segment, T, qk))(
            segment.poses, qs
        )

    expected = np.asarray(jax.jit(jax.vmap(readable))(q))
    chains_last = jax.jit(
        jax.vmap(lambda qs: chain_distances.rollout_distances(segment, segment.poses, qs))
    )
    found = np.asarray(chains_last(q))
    assert found.shape == expected.shape
    assert (expected < segment.clearance).sum() >= 5  # the spread puts bodies into contact
    np.testing.assert_allclose(found, expected, rtol=0, atol=1e-12)


def test_chain_minor_link_frames_equal_the_tree_poses():
    segment, q = _segment_and_joints("spatial-sphere", spread=1.0)
    robots = segment.robots
    flat = q.reshape(-1, q.shape[-1])  # (S, J)
    expected = np.asarray(jax.vmap(lambda qk: kr.link_poses(robots, qk))(flat))  # (S, L, 4, 4)
    frames = fk.link_frames(robots.layout.structure, robots.arrays, flat.T)
    for link, (R, p) in enumerate(frames):
        R = np.broadcast_to(np.asarray(R).reshape(3, 3, -1), (3, 3, flat.shape[0]))
        p = np.broadcast_to(np.asarray(p).reshape(3, -1), (3, flat.shape[0]))
        np.testing.assert_allclose(np.moveaxis(R, -1, 0), expected[:, link, :3, :3], atol=1e-13)
        np.testing.assert_allclose(p.T, expected[:, link, :3, 3], atol=1e-13)
