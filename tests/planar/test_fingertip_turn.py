"""A fingertip turn beyond pi in one step: the IK meets it modulo 2 pi, the joints go the
short way round by less than ``max_joint_step``, and the arm does not perform the roll.

The benchmark sweep 04_sweep_methods found such plans "solved" by the planner and rejected
by ``reconfig verify`` (rolling kinematics off by one fingertip circumference, 2 pi r_f).
Here one contact of the rounded-polygon example rolls 5.8 cm in one step (4.8 rad of its
12 mm fingertip, a world turn of 6.05 rad) while the object holds still: every check the
judgement had before passes, verify fails, and now the judgement names the step and
both energies penalise it by the same amount. Ordinary candidates are unaffected.
"""

from __future__ import annotations

import math
from functools import cache
from types import SimpleNamespace

import jax
import jax.numpy as jnp
import numpy as np

import reconfig  # noqa: F401  (x64)
from kernels.energy_weights import default_weights
from kernels.modes import FIXED, ROLL, SLIDE
from kernels.planar import energy as planar_energy
from kernels.planar import rollout as planar_rollout
from kernels.planar.chain import energy as chain_energy
from reconfig.config.loading import load_scene
from reconfig.planar import local_planner
from reconfig.planar import model as geometry
from reconfig.planar.document import plan_document, plan_external_wrenches
from reconfig.planar.placement import initial_state
from reconfig.verify import verify_plan
from tests.paths import ROOT

EXAMPLES = ROOT / "examples"
FIXED, ROLL = FIXED, ROLL
K = 2
ROLLING_AGENT = 0  # "top"
LONG_ROLL = 0.058  # m in one step: 4.83 rad of a 12 mm fingertip


@cache
def setup():
    scene = load_scene(EXAMPLES / "rounded-polygon.toml")
    start = np.asarray(scene.object.start, np.float64)
    segment = geometry.segment(scene, start, start)  # the object holds still
    model = geometry.force_model(scene, lever=0.05)
    contacts, q0 = initial_state(scene)
    return scene, segment, model, contacts, q0


def long_roll():
    """X, modes (n, K): agent 0 rolls LONG_ROLL in the first step; all else fixed."""
    scene = setup()[0]
    n = len(scene.agents)
    X = np.zeros((n, K))
    modes = np.full((n, K), FIXED)
    X[ROLLING_AGENT, 0] = LONG_ROLL
    modes[ROLLING_AGENT, 0] = ROLL
    return X, modes


@cache
def long_roll_rollout():
    scene, segment, _, contacts, q0 = setup()
    X, modes = long_roll()
    out = jax.jit(planar_rollout.rollout)(segment, contacts, q0, jnp.asarray(X), jnp.asarray(modes))
    return geometry.to_numpy(out)


def judged(out, X, modes, max_joint_step=0.5):
    scene = setup()[0]
    tip_radius = np.array([a.tip_radius for a in scene.agents])
    names = [a.name for a in scene.agents]
    return local_planner._geometric_violation(out, names, max_joint_step, X, modes, tip_radius)


def test_long_roll_passes_every_old_check_and_fails_verify():
    scene = setup()[0]
    out = long_roll_rollout()
    X, modes = long_roll()
    r = scene.agents[ROLLING_AGENT].tip_radius
    # The premise: the contact state turns the fingertip by more than pi (rolling on the
    # polygon's edge and corner: ds/r plus the normal's turn), the joints by the same
    # angle minus one whole turn, each joint by less than max_joint_step.
    contact_turn = out.tip_poses[1, ROLLING_AGENT, 2] - out.tip_poses[0, ROLLING_AGENT, 2]
    joint_turn = np.sum(out.q[1, ROLLING_AGENT]) - np.sum(out.q[0, ROLLING_AGENT])
    assert LONG_ROLL / r > math.pi and contact_turn > math.pi
    np.testing.assert_allclose(contact_turn - joint_turn, 2.0 * math.pi, atol=1e-9)
    assert np.max(np.abs(np.diff(out.q, axis=0))) < scene.planner.max_joint_step
    # Every check the judgement made before the fix passes.
    assert np.max(out.reach_error) < local_planner.REACH_TOLERANCE
    assert np.max(out.joint_limit_excess) <= local_planner.JOINT_LIMIT_TOLERANCE
    assert np.min(out.object_clearance) > 0 and np.min(out.agent_clearance) > 0
    # reconfig verify (independent of the planner) rejects the motion: the rolling
    # kinematics of the long step are off by one fingertip circumference.
    document = plan_document(
        scene,
        poses=out.poses,
        u=out.contacts.u,
        q=out.q,
        modes=np.concatenate([modes, np.full((len(scene.agents), 1), FIXED)], axis=1).T,
        forces=np.zeros((K + 1, len(scene.agents), 2)),
        external_wrenches=plan_external_wrenches(out.poses, scene),
        status="solved",
        message="",
        seed=0,
        subgoals=out.poses[[0, -1]],
        stats={},
    )
    report = verify_plan(document, scene)
    rolling = report.check("rolling kinematics")
    assert not rolling.ok
    np.testing.assert_allclose(rolling.worst, 2.0 * math.pi * r, rtol=1e-9)
    assert "step 0 (to 1)" in rolling.where and "'top'" in rolling.where
    assert report.check("joint step").ok  # why the old judgement let it through


def test_judgement_names_the_lost_turn():
    out = long_roll_rollout()
    X, modes = long_roll()
    reason = judged(out, X, modes)
    assert reason.startswith("step 1: agent 'top' ")
    assert "modulo 2 pi" in reason and "6.28e+00 rad lost" in reason


_CHAIN_ENERGY = jax.jit(chain_energy.chain_energy, static_argnums=(5, 6, 7))
_CHAIN_ENERGY_DEFAULTS = jax.jit(chain_energy.chain_energy)


def test_both_energies_penalise_the_long_roll_alike():
    scene, segment, model, contacts, q0 = setup()
    X, modes = long_roll()
    n = len(scene.agents)
    weights = default_weights(jnp.float64)
    # Jitted: op-by-op evaluation of these kernels takes a minute.
    readable = jax.jit(
        lambda X, m, lam: planar_energy.candidate_energy(
            segment, model, weights, contacts, q0, X, m, lam, force_iterations=10
        )
    )(jnp.asarray(X), jnp.asarray(modes), jnp.zeros(2 * n))
    problem = chain_energy.chain_problem(segment, model, contacts, q0, K)
    fast = _CHAIN_ENERGY(
        problem,
        weights,
        jnp.asarray(X.T[:, :, None]),
        jnp.asarray(modes.T[:, :, None]),
        jnp.zeros((K + 1, 2 * n, 1)),
        10,
        40,
        4,
    )
    # Independent: the limits and joint steps of the rollout (zero here), one lost turn
    # and the roll's excess over half a fingertip turn, in rad.
    out = long_roll_rollout()
    r = scene.agents[ROLLING_AGENT].tip_radius
    jumps = np.maximum(np.abs(np.diff(out.q, axis=0)) - 0.5, 0.0).max(axis=2).sum()
    expected = out.joint_limit_excess.sum() + jumps + 2.0 * math.pi + (LONG_ROLL / r - math.pi)
    np.testing.assert_allclose(float(readable.joint_limits), expected, rtol=1e-12)
    np.testing.assert_allclose(float(fast.joint_limits[0]), expected, rtol=1e-9)
    assert float(readable.energy) > float(weights.hard) * (2.0 * math.pi)
    # The annealer's float32 kernel counts the same whole turn.
    problem32 = geometry.cast_floats(problem, jnp.float32)
    fast32 = _CHAIN_ENERGY_DEFAULTS(
        problem32,
        geometry.cast_floats(weights, jnp.float32),
        jnp.asarray(X.T[:, :, None], jnp.float32),
        jnp.asarray(modes.T[:, :, None]),
        jnp.zeros((K + 1, 2 * n, 1), jnp.float32),
    )
    np.testing.assert_allclose(float(fast32.joint_limits[0]), expected, rtol=1e-5)


def test_half_turn_bound_in_the_judgement():
    """A consistent rollout (FK turns equal the contact turns): a roll of pi r_f or less
    per step passes, a longer one is named with its step, agent and amount."""
    steps, n, r = 3, 2, 0.01
    q = np.zeros((steps + 1, n, 3))
    q[:, :, 2] = np.arange(steps + 1)[:, None] * 0.3
    rollout = SimpleNamespace(
        q=q,
        tip_poses=np.concatenate([np.zeros((steps + 1, n, 2)), q.sum(-1, keepdims=True)], 2),
        reach_error=np.zeros((steps + 1, n)),
        joint_limit_excess=np.zeros((steps + 1, n)),
        object_clearance=np.ones((steps + 1, n)),
        obstacle_clearance=np.ones((steps + 1, n)),
        agent_clearance=np.where(np.eye(n, dtype=bool), np.inf, 1.0)[None].repeat(steps + 1, 0),
        object_obstacle_clearance=np.ones(steps + 1),
    )
    names, radii = ["a", "b"], np.full(n, r)
    modes = np.full((n, steps), ROLL)
    X = np.full((n, steps), 0.999 * math.pi * r)
    assert local_planner._geometric_violation(rollout, names, 0.5, X, modes, radii) == ""
    X[1, 2] = -0.04
    reason = local_planner._geometric_violation(rollout, names, 0.5, X, modes, radii)
    assert reason.startswith("step 3: agent 'b' rolls 4.00e-02 m in the step from 2, 4.00 rad")
    modes[1, 2] = SLIDE  # sliding does not move the point on the fingertip
    assert local_planner._geometric_violation(rollout, names, 0.5, X, modes, radii) == ""


def test_ordinary_and_wide_candidates_agree_in_both_energies():
    """Random candidates: ordinary ones (4 mm) lose no turn, so the continuity part of
    ``joint_limits`` is the joint-step excess alone; wide ones (3 cm) do lose turns, and
    both energies count them like an independent NumPy sum over the readable rollouts."""
    scene, segment, model, contacts, q0 = setup()
    n = len(scene.agents)
    weights = default_weights(jnp.float64)
    problem = chain_energy.chain_problem(segment, model, contacts, q0, 6)
    r = np.array([a.tip_radius for a in scene.agents])
    readable = jax.jit(
        jax.vmap(
            lambda X, m, lam: planar_energy.candidate_energy(
                segment, model, weights, contacts, q0, X, m, lam, force_iterations=10
            )
        )
    )
    rollouts = jax.jit(jax.vmap(lambda x, m: planar_rollout.rollout(segment, contacts, q0, x, m)))
    rng = np.random.default_rng(7)
    for scale, lossy in ((0.004, False), (0.03, True)):
        X = rng.normal(0.0, scale, (16, n, 6))
        modes = rng.integers(0, 3, (16, n, 6))
        lam = rng.uniform(0.0, 2.0, (16, 7, 2 * n))
        ref = readable(jnp.asarray(X), jnp.asarray(modes), jnp.asarray(lam))
        fast = _CHAIN_ENERGY(
            problem,
            weights,
            jnp.asarray(X.transpose(2, 1, 0)),
            jnp.asarray(modes.transpose(2, 1, 0)),
            jnp.asarray(lam.transpose(1, 2, 0)),
            10,
            40,
            4,
        )
        np.testing.assert_allclose(fast.joint_limits, ref.joint_limits, rtol=1e-9, atol=1e-9)
        out = geometry.to_numpy(rollouts(jnp.asarray(X), jnp.asarray(modes)))
        q = out.q  # (C, K+1, n, L)
        jumps = np.maximum(np.abs(np.diff(q, axis=1)) - 0.5, 0.0).max(axis=3).sum(axis=(1, 2))
        offset = np.diff(out.tip_poses[..., 2], axis=1) - np.diff(q.sum(-1), axis=1)
        whole = np.rint(offset / (2.0 * math.pi))
        np.testing.assert_allclose(offset, 2.0 * math.pi * whole, atol=1e-9)  # whole turns
        lost = 2.0 * math.pi * np.abs(whole).sum(axis=(1, 2))
        rolled = np.where(modes == ROLL, np.abs(X), 0.0) / r[None, :, None]
        beyond = np.maximum(rolled - math.pi, 0.0).sum(axis=(1, 2))
        limits = out.joint_limit_excess.sum(axis=(1, 2))
        np.testing.assert_allclose(
            np.asarray(ref.joint_limits), limits + jumps + lost + beyond, rtol=1e-9, atol=1e-12
        )
        assert np.any(lost > 0) == lossy and np.any(beyond > 0) == lossy
