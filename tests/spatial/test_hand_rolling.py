"""A hand's fingertips roll as its joints allow (``kernels.spatial.robots.solve_tips``).

On ``examples/hand-sphere-roll.toml`` (the arm held within 0.01 rad, three flexed
Allegro fingers) the sphere is turned about the palm normal with every fingertip
rolling from a zero RVM: the inverse kinematics solves each fingertip's rolling with
the joints. Checked apart from the kernel, from the rollout's joint angles alone
(forward kinematics in NumPy's terms: the fingertip centres and rotations) and the
object's poses:

- every fingertip centre lies ``R + r`` from the sphere's centre (contact holds);
- no slip: the fingertip's material point at the contact stays put on the object to
  second order (its displacement over a step is far below what sliding would give);
- the object turns relative to the palm by most of the commanded turn (the palm itself
  turns by less than the arm's slack allows).

The same turn with the fingertips held fixed (``FIXED``: no rolling) misses by
millimetres: the rolling is what makes the turn possible."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import reconfig  # noqa: F401  (float64)
from kernels.modes import FIXED, ROLL
from kernels.spatial import robots as kr
from kernels.spatial import rollout as sr
from reconfig.config.loading import load_scene
from reconfig.spatial import model as sg
from reconfig.spatial.placement import initial_state
from reconfig.spatial.robot_model import scene_robots
from tests.paths import EXAMPLES

# Compiles the hand's rollout (19 joints, three fingertips): run by .ci/run's slow pass.
pytestmark = pytest.mark.slow

STEPS, TURN = 6, 0.24  # rad about the palm normal (world z), 0.04 rad a step


def _rotation(q) -> np.ndarray:
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _angle(R) -> float:
    return float(np.arccos(np.clip((np.trace(R) - 1) / 2, -1.0, 1.0)))


@pytest.fixture(scope="module")
def turned():
    scene = load_scene(EXAMPLES / "hand-sphere-roll.toml")
    contacts, q = initial_state(scene)
    start = np.asarray(scene.object.start, float)
    poses = np.array(
        [
            np.r_[start[:3], np.cos(a / 2), 0.0, 0.0, np.sin(a / 2)]
            for a in np.linspace(0.0, TURN, STEPS + 1)
        ]
    )
    segment = sg.segment(scene, poses)
    n = len(scene.agents)
    run = jax.jit(lambda X, m: sr.rollout(segment, contacts, jnp.asarray(q), X, m, 8))
    X = jnp.zeros((n, STEPS, 2))
    rolled = run(X, jnp.full((n, STEPS), ROLL, jnp.int32))
    held = run(X, jnp.full((n, STEPS), FIXED, jnp.int32))
    return scene, segment, poses, rolled, held


def _tips(segment, qs):
    frames = [
        kr.tip_frames(segment.robots, kr.link_poses(segment.robots, jnp.asarray(q))) for q in qs
    ]
    return np.array([np.asarray(R) for R, _ in frames]), np.array(
        [np.asarray(p) for _, p in frames]
    )


def test_rolling_fingertips_follow_a_turn_without_slipping(turned):
    scene, segment, poses, rolled, _ = turned
    assert all(segment.robots.layout.spin_free)
    R_F, p_F = _tips(segment, np.asarray(rolled.q))
    radius, r = scene.object.shape.radius, np.array([a.tip_radius for a in scene.agents])
    centres = poses[:, :3]
    gaps = np.linalg.norm(p_F - centres[:, None], axis=2) - (radius + r[None])
    assert np.max(np.abs(gaps)) < 1e-4  # the planner's reach tolerance
    # The fingertip's material point at the contact (tip frame), held from step k to k+1.
    R_O = np.array([_rotation(T[3:]) for T in poses])
    rolled_total = 0.0
    for k in range(STEPS):
        normal = (p_F[k] - centres[k]) / np.linalg.norm(p_F[k] - centres[k], axis=1)[:, None]
        contact = p_F[k] - r[:, None] * normal  # world
        local_f = np.einsum("nji,nj->ni", R_F[k], contact - p_F[k])
        local_o = (contact - centres[k]) @ R_O[k]  # the object's material point, object frame
        moved_f = np.einsum("nij,nj->ni", R_F[k + 1], local_f) + p_F[k + 1]
        moved_o = local_o @ R_O[k + 1].T + centres[k + 1]
        slip = np.linalg.norm(moved_f - moved_o, axis=1)
        # Sliding by the turn would move them apart by about R * 0.04 = 0.8 mm.
        assert np.all(slip < 5e-5), (k, slip)
        rel = [R_O[k + 1].T @ R_F[k + 1][i] @ (R_O[k].T @ R_F[k][i]).T for i in range(len(r))]
        rolled_total += min(_angle(x) for x in rel)
    assert rolled_total > 0.5 * TURN  # the fingertips turned relative to the object


def test_the_object_turns_relative_to_the_palm(turned):
    scene, segment, poses, rolled, _ = turned
    entry = scene_robots(scene).robots[0]
    palm = entry.tree.links.index("palm") + entry.link_offset
    first, last = (
        np.asarray(kr.link_poses(segment.robots, jnp.asarray(q)))[palm, :3, :3]
        for q in (rolled.q[0], rolled.q[-1])
    )
    relative = (first.T @ _rotation(poses[0, 3:])).T @ (last.T @ _rotation(poses[-1, 3:]))
    assert _angle(last @ first.T) < 0.05  # the arm's slack: 0.01 rad a joint
    assert _angle(relative) > 0.85 * TURN  # the fingers did the rest


def test_fixed_fingertips_cannot_make_the_turn(turned):
    *_, rolled, held = turned
    assert np.max(np.asarray(rolled.position_error)) < 1e-4
    assert np.max(np.asarray(held.position_error)) > 1e-3
