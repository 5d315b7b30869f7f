"""``planner.min_holding_contacts``: the proposals of both annealing kernels and their
random candidates keep every step's holding (fixed or rolling) contacts at the rule,
counted here in NumPy; without the rule the same proposals break it (so the checks can
fail); the judgement names the first step that breaks it."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from kernels import annealer
from kernels.modes import FIXED, ROLL, SLIDE, keep_holding
from kernels.planar.chain import annealer as chain_annealer
from reconfig.holding_contacts import holding_violation


def holding(modes: np.ndarray, agent_axis: int) -> np.ndarray:
    return (np.asarray(modes) != SLIDE).sum(axis=agent_axis)


def reference_keep_holding(new, old, required, agent_axis):
    """Step by step, in plain Python: a step of ``new`` is taken unless it holds fewer
    than min(required, n) contacts and fewer than the same step of ``old``."""
    new, old = (
        np.moveaxis(np.asarray(new), agent_axis, -1),
        np.moveaxis(np.asarray(old), agent_axis, -1),
    )
    out = new.copy()
    need = min(required, new.shape[-1])
    for index in np.ndindex(new.shape[:-1]):
        after, before = np.sum(new[index] != SLIDE), np.sum(old[index] != SLIDE)
        if after < need and after < before:
            out[index] = old[index]
    return np.moveaxis(out, -1, agent_axis)


@pytest.mark.parametrize("required", [0, 1, 2, 3, 5])
@pytest.mark.parametrize("agent_axis", [0, 1])
def test_keep_holding_matches_a_step_by_step_reference(required, agent_axis):
    rng = np.random.default_rng(required + 10 * agent_axis)
    shape = (3, 9, 4) if agent_axis == 1 else (3, 9)
    new = rng.integers(0, 3, shape)
    old = rng.integers(0, 3, shape)
    got = keep_holding(jnp.asarray(new), jnp.asarray(old), jnp.int32(required), agent_axis)
    np.testing.assert_array_equal(
        np.asarray(got), reference_keep_holding(new, old, required, agent_axis)
    )


def _planar_proposals(required: int, iterations: int = 300):
    """Chain-kernel proposals chained ``iterations`` times from every contact rolling,
    each one taken (flip probability 1): the modes seen, (iterations, K, n, C)."""
    K, n, C = 6, 3, 16
    X = jnp.zeros((K, n, C))
    modes = jnp.full((K, n, C), ROLL, jnp.int32)
    step = jax.jit(
        lambda it, X, m: chain_annealer.propose(
            jnp.uint32(7), it, X, m, jnp.float32(1e-3), jnp.float32(1.0), 2, jnp.int32(required)
        )
    )
    seen = []
    for it in range(iterations):
        X, modes = step(jnp.int32(it), X, modes)
        seen.append(np.asarray(modes))
    return np.stack(seen)


def test_chain_kernel_proposals_keep_two_contacts_holding():
    seen = _planar_proposals(2)
    assert holding(seen, agent_axis=2).min() >= 2
    assert (seen == SLIDE).any()  # the rule still lets one contact slide
    # The control: without the rule the same random walk leaves steps with fewer.
    assert holding(_planar_proposals(0), agent_axis=2).min() < 2


def test_readable_kernel_proposals_keep_two_contacts_holding():
    n, K = 3, 6

    def walk(required):
        X, modes = jnp.zeros((n, K, 2)), jnp.full((n, K), FIXED, jnp.int32)
        step = jax.jit(lambda k, X, m: annealer.propose(k, X, m, 1e-3, 1.0, 2, jnp.int32(required)))
        seen = []
        for k in jax.random.split(jax.random.PRNGKey(3), 400):
            X, modes = step(k, X, modes)
            seen.append(np.asarray(modes))
        return np.stack(seen)

    seen = walk(2)
    assert holding(seen, agent_axis=1).min() >= 2 and (seen == SLIDE).any()
    assert holding(walk(0), agent_axis=1).min() < 2


def test_random_candidates_keep_the_rule():
    K, n, C = 8, 3, 64
    _, modes = chain_annealer.random_candidates(
        jnp.uint32(1), jnp.int32(0), (K, n, C), jnp.float32(1e-3), jnp.float32, jnp.int32(2)
    )
    assert holding(modes, agent_axis=1).min() >= 2
    _, free = chain_annealer.random_candidates(
        jnp.uint32(1), jnp.int32(0), (K, n, C), jnp.float32(1e-3), jnp.float32, jnp.int32(0)
    )
    assert holding(free, agent_axis=1).min() < 2


def test_readable_random_selection_keeps_the_rule():
    n, K = 3, 8
    # An energy that rewards sliding: the best draw slides as much as the rule allows.
    X, modes, _, _ = annealer.random_selection(
        lambda X, m, lam: (-jnp.sum(m == SLIDE).astype(jnp.float32), lam),
        jax.random.PRNGKey(0),
        (n, K),
        64,
        1e-3,
        jnp.zeros(1),
        2,
    )
    assert holding(modes, agent_axis=0).min() >= 2


def test_the_judgement_names_the_first_step_short_of_holding():
    modes = np.array(
        [[FIXED, SLIDE, SLIDE, ROLL], [ROLL, SLIDE, FIXED, ROLL], [SLIDE, ROLL, SLIDE, SLIDE]]
    )
    assert holding_violation(modes, 1) == ""
    assert holding_violation(modes, 2) == (
        "step 1: 1 contact(s) hold (fixed or rolling) where planner.min_holding_contacts needs 2"
    )
    # Two agents: "at least three" means every contact.
    assert holding_violation(modes[:2, [0, 3]], 3) == ""
    assert "step 0" in holding_violation(modes[[0, 2]], 3)
