"""The planar candidate energy: each term against a closed form or the force QP."""

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from kernels.energy_weights import default_weights
from kernels.modes import ROLL, SLIDE
from kernels.planar import energy as planar_energy
from reconfig.config.loading import load_scene
from reconfig.planar import model as geometry
from tests.paths import ROOT
from tests.planar.test_planar_rollout import start_of

EXAMPLES = ROOT / "examples"
energy = jax.jit(planar_energy.candidate_energy, static_argnames="force_iterations")


def setup(name, motion=(0.004, 0.0, 0.05)):
    scene = load_scene(EXAMPLES / f"{name}.toml")
    _, contacts, q0, _ = start_of(scene)
    start = np.asarray(scene.object.start)
    segment = geometry.segment(scene, start, start + np.asarray(motion))
    model = geometry.force_model(scene, lever=0.05)
    return scene, segment, model, contacts, q0


def test_external_wrenches_closed_form():
    _, segment, model, _, _ = setup("three-arms-ellipse", motion=(0.01, 0.0, 0.0))
    poses = jnp.asarray([[0.0, 0.3, 0.0], [0.01, 0.3, 0.0], [0.02, 0.3, 0.0]])
    w = planar_energy.external_wrenches(poses, model)
    # Pure translation along +x on a table: friction f_max = mu m g opposes it, no torque.
    f_max = 0.3 * 0.4 * 9.81
    np.testing.assert_allclose(w, np.tile([-f_max, 0.0, 0.0], (3, 1)), atol=1e-12)


def test_holding_motion_is_admissible_and_terms_match_closed_forms():
    scene, segment, model, contacts, q0 = setup("disc-vertical")
    n, K = 3, 6
    X = jnp.asarray(np.linspace(-0.001, 0.001, n * K).reshape(n, K))
    modes = jnp.full((n, K), ROLL).at[0].set(SLIDE)
    terms = energy(
        segment,
        model,
        default_weights(jnp.float64),
        contacts,
        q0,
        X,
        modes,
        jnp.zeros(2 * n),
        force_iterations=400,
    )
    assert float(terms.reach) < 1e-9 and float(terms.joint_limits) == 0.0
    assert float(terms.penetration) == 0.0
    assert float(terms.sliding) == pytest.approx(float(np.sum(np.abs(np.asarray(X)[0]))))
    assert float(terms.smoothness) == pytest.approx(float(np.sum(np.diff(np.asarray(X)) ** 2)))
    # The grasp carries the disc's weight while it moves: equilibrium is reachable.
    assert float(terms.force) < 1e-2 * (K + 1)


def test_unreachable_and_penetrating_motions_are_penalised():
    scene, segment, model, contacts, q0 = setup("three-arms-ellipse")
    n, K = 3, 4
    weights = default_weights(jnp.float64)
    fixed = jnp.zeros((n, K), int)
    base = energy(
        segment,
        model,
        weights,
        contacts,
        q0,
        jnp.zeros((n, K)),
        fixed,
        jnp.zeros(2 * n),
        force_iterations=50,
    )
    # Sliding every contact half way round the ellipse leaves the arms behind.
    far = jnp.full((n, K), 0.04)
    slide = jnp.full((n, K), SLIDE)
    away = energy(
        segment, model, weights, contacts, q0, far, slide, jnp.zeros(2 * n), force_iterations=50
    )
    assert float(away.reach) + float(away.penetration) + float(away.joint_limits) > 1e-3
    assert float(away.energy) > float(base.energy) + 1.0


def test_force_term_sees_a_grasp_that_cannot_hold():
    """Frictionless contacts on a disc push through its centre: they cannot resist the
    table's torque on a turning disc (forces are unbounded in the NNLS, so squeezing
    harder never helps). With friction they can."""
    scene, segment, model, contacts, q0 = setup("disc-vertical", motion=(0.0, 0.0, 0.1))
    n, K = 3, 2
    table = model._replace(support_friction=jnp.asarray(0.5), gravity=jnp.zeros(2))
    frictionless = table._replace(mu=jnp.zeros(3), holding_mu=jnp.zeros(3))
    weights = default_weights(jnp.float64)
    args = (contacts, q0, jnp.zeros((n, K)), jnp.zeros((n, K), int), jnp.zeros(2 * n))
    held = energy(segment, table, weights, *args, force_iterations=400)
    slipping = energy(segment, frictionless, weights, *args, force_iterations=400)
    # Table torque m_max = mu_O m g c with c = 2R/3: every step misses it entirely
    # (scaled by the lever arm, 0.05 m).
    m_max = 0.5 * 0.2 * 9.81 * (2 * 0.05 / 3)
    assert float(slipping.force) == pytest.approx((K + 1) * m_max / 0.05, rel=1e-3)
    assert float(held.force) < 1e-3
    # The margin term alone sees the holding contacts' shrunken cones: shrunk to nothing
    # (margin 1) it misses the same table torque, while the hard force term still holds.
    no_margin = energy(
        segment, table._replace(holding_mu=jnp.zeros(3)), weights, *args, force_iterations=400
    )
    assert float(no_margin.force) < 1e-3
    assert float(no_margin.friction_margin) == pytest.approx((K + 1) * m_max / 0.05, rel=1e-3)
    assert float(held.friction_margin) < 1e-3


def test_weights_are_traced_not_static():
    _, segment, model, contacts, q0 = setup("three-arms-ellipse")
    traces = []

    @partial(jax.jit, static_argnames="force_iterations")
    def counted(*args, force_iterations):
        traces.append(1)
        return planar_energy.candidate_energy(*args, force_iterations=force_iterations)

    n, K = 3, 3
    for hard in (1e3, 1e4, 1e5):
        weights = default_weights(jnp.float64)._replace(hard=jnp.asarray(hard))
        counted(
            segment,
            model,
            weights,
            contacts,
            q0,
            jnp.zeros((n, K)),
            jnp.zeros((n, K), int),
            jnp.zeros(2 * n),
            force_iterations=10,
        )
    assert len(traces) == 1


def test_the_violation_step_counts_each_hard_part_over_its_tolerance():
    """``violation`` adds a constant per hard part above its tolerance, however small its
    excess; parts at or below their tolerance, and soft parts, add nothing."""
    from kernels.energy_weights import VIOLATION_TOLERANCES, EnergyParts, weighted_energy

    tol = VIOLATION_TOLERANCES
    zero = jnp.zeros(())
    parts = EnergyParts(
        reach=jnp.asarray(1.01 * tol["reach"]),  # over
        joint_limits=jnp.asarray(tol["joint_limits"]),  # at: not over
        penetration=jnp.asarray(2.5e-5),  # over (a 25 um overlap)
        force=zero,
        sliding=jnp.asarray(0.3),  # soft: never counted
        smoothness=zero,
        clearance_shortfall=zero,
        joint_margin_shortfall=zero,
        quality=zero,
        friction_margin=zero,
    )
    weights = default_weights(jnp.float64)
    without = float(weighted_energy(weights, parts))
    stepped = float(weighted_energy(weights._replace(violation=jnp.asarray(10.0)), parts))
    assert stepped - without == pytest.approx(20.0)
    hard = float(weights.hard) * (1.01 * tol["reach"] + tol["joint_limits"] + 2.5e-5)
    assert without == pytest.approx(hard + float(weights.sliding) * 0.3)
