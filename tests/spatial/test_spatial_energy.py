"""The spatial annealer energy's force terms (MODEL.md §4, §7): equilibrium within the
full friction pyramids is a hard residual; within the holding contacts' shrunken
pyramids (the margin the refinement aims at) a soft one."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import pytest

import reconfig  # noqa: F401  (float64)
from kernels.modes import FIXED
from kernels.spatial import energy as spatial_energy
from reconfig.config import loading
from reconfig.spatial import model as sg
from reconfig.spatial.placement import initial_state
from tests.paths import EXAMPLES


@pytest.mark.slow  # about 30 s: compiles the spatial energy
def test_the_margin_term_alone_sees_the_shrunken_pyramids():
    scene = loading.load_scene(EXAMPLES / "spatial-sphere.toml")
    contacts, q0 = initial_state(scene)
    n, K = len(scene.agents), 2
    start = scene.object.start
    segment = sg.segment(scene, sg.segment_poses(start, start, K))  # held still
    X = jnp.zeros((n, K, 2))
    modes = jnp.full((n, K), FIXED, jnp.int32)
    lam = jnp.zeros((K + 1, 4 * n))
    weights = spatial_energy.default_weights()

    energy = jax.jit(spatial_energy.candidate_energy, static_argnames="force_iterations")

    def terms(seg):
        return energy(seg, contacts, q0, X, modes, lam, weights, force_iterations=2000)[0]

    held = terms(segment)
    zeros = jnp.zeros(n)
    collapsed = terms(segment._replace(holding_mu=zeros))  # margin 1: no friction to use
    frictionless = terms(segment._replace(mu=zeros, holding_mu=zeros))
    # The start grasp holds the sphere within its cones, and within 70% of them.
    assert float(held.force) < 1e-3
    assert float(held.friction_margin) < 1e-3
    # Shrinking the holding cones changes the margin term only: it then misses what the
    # frictionless grasp's hard term misses (the sphere's weight needs friction).
    assert float(collapsed.force) == pytest.approx(float(held.force), abs=1e-9)
    assert float(frictionless.force) > 0.1
    assert float(collapsed.friction_margin) == pytest.approx(float(frictionless.force), rel=1e-6)
    rise = float(collapsed.energy - held.energy)
    expected = float(weights.friction_margin) * float(
        collapsed.friction_margin - held.friction_margin
    )
    assert rise == pytest.approx(expected, rel=1e-9)
    # The violation step: the frictionless grasp breaks the force rule and no other, so
    # its energy rises by one step; the held grasp breaks none.
    stepped_weights = weights._replace(violation=jnp.asarray(10.0))
    frictionless_segment = segment._replace(mu=zeros, holding_mu=zeros)
    for seg, before, steps in ((frictionless_segment, frictionless, 1), (segment, held, 0)):
        after = energy(seg, contacts, q0, X, modes, lam, stepped_weights, force_iterations=2000)
        assert float(after[0].energy - before.energy) == pytest.approx(10.0 * steps, abs=1e-9)
