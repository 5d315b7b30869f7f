"""Fingertip targets: rolling turns the tip as a coin rolls round a coin; fixed contacts
keep it still relative to the object; the squeeze scales only the normal part; a step's
forces are held over the motion from it; the first motion eases in from rest."""

from __future__ import annotations

import numpy as np

from reconfig.replay.rotations import rotvec_of_matrix
from reconfig.replay.scene_parts import PlanInWorld
from reconfig.replay.tip_motion import ease_in, tip_path


def _around_a_sphere(mode: str, turn: float, steps: int = 400, radius=0.05, tip=0.012):
    angles = np.linspace(0.0, turn, steps)
    normals = np.stack([np.cos(angles), np.sin(angles), 0 * angles], -1)[:, None]
    plan = PlanInWorld(
        positions=np.zeros((steps, 3)),
        rotations=np.broadcast_to(np.eye(3), (steps, 3, 3)).copy(),
        points=radius * normals,
        normals=normals,
        forces=-2.0 * normals + np.array([0.0, 0.0, 0.5]),
        modes=tuple((mode,) for _ in range(steps)),
    )
    return tip_path(plan, np.array([tip]), squeeze_scale=3.0), radius, tip


def test_rolling_round_a_sphere_turns_the_tip_by_the_coin_rule():
    path, radius, tip = _around_a_sphere("roll", 0.5)
    # A sphere of radius r rolling without slip round a circle of radius R turns by
    # (R + r) / r times the angle its centre sweeps, about the circle's axis.
    turned = rotvec_of_matrix(path.rotations[-1, 0])
    np.testing.assert_allclose(turned, [0.0, 0.0, 0.5 * (radius + tip) / tip], rtol=1e-4)


def test_fixed_and_sliding_tips_keep_their_orientation_to_the_object():
    for mode in ("fixed", "slide"):
        path, _, _ = _around_a_sphere(mode, 1.0, steps=20)
        np.testing.assert_allclose(path.rotations, np.broadcast_to(np.eye(3), path.rotations.shape))


def test_squeeze_scales_the_normal_part_only():
    path, radius, tip = _around_a_sphere("fixed", 0.5, steps=5)
    n = path.normals
    np.testing.assert_allclose(np.einsum("sni,sni->sn", path.forces, n), -6.0)
    tangential = path.forces - np.einsum("sni,sni->sn", path.forces, n)[..., None] * n
    np.testing.assert_allclose(
        tangential, np.broadcast_to([0.0, 0.0, 0.5], tangential.shape), atol=1e-12
    )
    np.testing.assert_allclose(path.planned_normal_forces, 2.0)
    np.testing.assert_allclose(path.centres, (radius + tip) * n)


def test_a_steps_forces_are_held_over_the_motion_to_the_next():
    # FORMATS.md: a step's forces balance the external wrench of the motion from it to
    # the next, and the last step is at rest; blending towards the last step's forces
    # drops the table's friction the last motion still meets (the fingertips let go).
    path, _, _ = _around_a_sphere("fixed", 0.5, steps=4)
    steps = len(path.centres)
    for k in range(steps - 1):
        targets = path.at(k, np.array([0.0, 0.5, 1.0]), duration=0.1)
        np.testing.assert_array_equal(targets.forces, np.broadcast_to(path.forces[k], (3, 1, 3)))
        np.testing.assert_allclose(targets.centres[-1], path.centres[k + 1])


def test_the_first_motion_eases_in_from_rest():
    tau = np.linspace(0.0, 1.0, 1001)
    fractions, rates = ease_in(tau)
    assert (fractions[0], fractions[-1], rates[0], rates[-1]) == (0.0, 1.0, 0.0, 1.0)
    np.testing.assert_allclose(np.gradient(fractions, tau)[1:-1], rates[1:-1], atol=1e-6)
    path, _, _ = _around_a_sphere("fixed", 0.5, steps=4)
    eased = path.at(0, fractions[[0, 500]], 0.1, rates[[0, 500]])
    np.testing.assert_allclose(eased.velocities[0], 0.0)
    full = path.at(0, fractions[[500]], 0.1)
    np.testing.assert_allclose(eased.velocities[1], rates[500] * full.velocities[0])


def test_a_step_lasts_longer_where_a_fingertip_would_move_faster_than_the_limit():
    """20 steps round a 5 cm sphere sweep 1 rad: each moves the tip centre (6.2 cm from
    the centre) by the chord 2 (R + r) sin(1 / 38) = 3.26 mm, which at 0.05 m/s takes
    65 ms, less than the 0.1 s step; at 0.01 m/s it takes 0.326 s."""
    path, radius, tip = _around_a_sphere("slide", 1.0, steps=20)
    chord = 2 * (radius + tip) * np.sin(0.5 / 19)
    np.testing.assert_allclose(path.durations(0.1, 0.05), np.full(19, 0.1))
    np.testing.assert_allclose(path.durations(0.1, 0.01), np.full(19, chord / 0.01), rtol=1e-12)
    targets = path.at(3, np.array([0.5]), chord / 0.01)
    np.testing.assert_allclose(np.linalg.norm(targets.velocities[0, 0]), 0.01, rtol=1e-12)
