"""The chain kernel (chains on the minor axis) against the readable per-candidate code."""

from functools import cache

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import reconfig  # noqa: F401  (x64)
from kernels import counter_rng
from kernels.energy_weights import default_weights
from kernels.planar import energy as planar_energy
from kernels.planar import rollout as planar_rollout
from kernels.planar import shapes as planar_shapes
from kernels.planar.chain import annealer as chain_annealer
from kernels.planar.chain import energy as chain_energy
from kernels.planar.chain import geometry as chain_geometry
from reconfig.config.loading import load_scene
from reconfig.planar import model as geometry
from reconfig.planar.placement import initial_state
from tests.paths import ROOT

EXAMPLES = ROOT / "examples"
K = 6
FIELDS = (
    "energy",
    "reach",
    "joint_limits",
    "penetration",
    "force",
    "sliding",
    "smoothness",
    "clearance_shortfall",
    "joint_margin_shortfall",
    "quality",
)


@cache
def setup(name):
    scene = load_scene(EXAMPLES / f"{name}.toml")
    start = np.asarray(scene.object.start)
    segment = geometry.segment(scene, start, start + np.array([0.01, -0.005, 0.12]))
    model = geometry.force_model(scene, lever=0.05)
    contacts, q0 = initial_state(scene)
    problem = chain_energy.chain_problem(segment, model, contacts, q0, K)
    return scene, segment, model, contacts, q0, problem


@cache
def readable_energy():
    def one(segment, model, weights, contacts, q0, X, modes, lam):
        return planar_energy.candidate_energy(
            segment, model, weights, contacts, q0, X, modes, lam, force_iterations=10
        )

    return jax.jit(jax.vmap(one, in_axes=(None, None, None, None, None, 0, 0, 0)))


@cache
def fast_energy(clearance_iterations, substeps):
    return jax.jit(
        lambda problem, weights, X, modes, lam: chain_energy.chain_energy(
            problem, weights, X, modes, lam, 10, clearance_iterations, substeps
        )
    )


def random_candidates(n, chains=12, seed=0, scale=0.004):
    rng = np.random.default_rng(seed)
    X = rng.normal(0.0, scale, (chains, n, K))
    modes = rng.integers(0, 3, (chains, n, K))
    lam = rng.uniform(0.0, 2.0, (chains, K + 1, 2 * n))
    return X, modes, lam


@pytest.mark.parametrize(
    "name",
    [
        "three-arms-ellipse",
        # Its own float64 compilation of both energies (about a minute): the slow pass.
        pytest.param("three-arms-ellipse-obstacle", marks=pytest.mark.slow),
        "disc-vertical",
        "rounded-polygon",
    ],
)
def test_chain_energy_equals_the_readable_energy_in_float64(name):
    scene, segment, model, contacts, q0, problem = setup(name)
    n = len(scene.agents)
    weights = default_weights(jnp.float64)
    X, modes, lam = random_candidates(n)
    ref = readable_energy()(segment, model, weights, contacts, q0, X, modes, lam)
    # Exact clearances (40 golden steps) and 4 RK4 substeps, as the readable code.
    fast = fast_energy(40, 4)(
        problem, weights, X.transpose(2, 1, 0), modes.transpose(2, 1, 0), lam.transpose(1, 2, 0)
    )
    overlap_terms = ("energy", "penetration", "clearance_shortfall")
    for field in FIELDS:
        if field not in overlap_terms:
            a, b = np.asarray(getattr(ref, field)), np.asarray(getattr(fast, field))
            np.testing.assert_allclose(b, a, rtol=1e-9, atol=1e-9, err_msg=field)
    # Where bodies overlap, the kernel measures the exact depth (minimum translation
    # distance), the readable code the depth of the deepest axis point, a lower bound:
    # equal where nothing overlaps, never smaller otherwise.
    pen_ref, pen_fast = np.asarray(ref.penetration), np.asarray(fast.penetration)
    apart = pen_ref == 0.0
    assert apart.any()
    np.testing.assert_allclose(pen_fast[apart], 0.0, atol=1e-12)
    assert np.all(pen_fast >= pen_ref - 1e-12)
    for field in overlap_terms:
        a, b = np.asarray(getattr(ref, field)), np.asarray(getattr(fast, field))
        np.testing.assert_allclose(b[apart], a[apart], rtol=1e-9, atol=1e-9, err_msg=field)
    soft = lambda t: (  # noqa: E731  the energy without its overlap-dependent terms
        np.asarray(t.energy)
        - 1e3 * np.asarray(t.penetration)
        - 10.0 * np.asarray(t.clearance_shortfall)
    )
    np.testing.assert_allclose(soft(fast), soft(ref), rtol=1e-9, atol=1e-7)
    np.testing.assert_allclose(
        np.asarray(fast.lam).transpose(2, 0, 1), np.asarray(ref.weights_lambda), atol=1e-9
    )
    assert np.ptp(np.asarray(ref.energy)) > 1.0  # the candidates differ: not a vacuous match


def test_joint_step_excess_is_counted_alike_in_both_energies():
    """With a small ``joint_step`` every candidate's joints jump: both energies add each
    agent's worst per-step excess to ``joint_limits``, equal to a NumPy sum over the
    readable rollout's joint angles."""
    scene, segment, model, contacts, q0, problem = setup("three-arms-ellipse")
    n = len(scene.agents)
    weights = default_weights(jnp.float64)._replace(joint_step=jnp.asarray(0.02))
    X, modes, lam = random_candidates(n, seed=5)
    ref = readable_energy()(segment, model, weights, contacts, q0, X, modes, lam)
    fast = fast_energy(40, 4)(
        problem, weights, X.transpose(2, 1, 0), modes.transpose(2, 1, 0), lam.transpose(1, 2, 0)
    )
    np.testing.assert_allclose(fast.joint_limits, ref.joint_limits, rtol=1e-9, atol=1e-9)
    rollouts = jax.jit(jax.vmap(lambda x, m: planar_rollout.rollout(segment, contacts, q0, x, m)))(
        jnp.asarray(X), jnp.asarray(modes)
    )
    q = np.asarray(rollouts.q)  # (C, K+1, n, L)
    jumps = np.maximum(np.abs(np.diff(q, axis=1)) - 0.02, 0.0).max(axis=3).sum(axis=(1, 2))
    limits = np.asarray(rollouts.joint_limit_excess).sum(axis=(1, 2))
    np.testing.assert_allclose(np.asarray(ref.joint_limits), jumps + limits, rtol=1e-9, atol=1e-12)
    assert np.all(jumps > 0)  # the term is exercised, not vacuously zero


@pytest.mark.slow  # about 50 s: the obstacle scene's energy compiled at two accuracies
def test_default_accuracy_stays_close_to_the_exact_energy():
    """12 clearance steps and one RK4 step (the kernel's defaults) change little."""
    scene, segment, model, contacts, q0, problem = setup("three-arms-ellipse-obstacle")
    n = len(scene.agents)
    weights = default_weights(jnp.float64)
    X, modes, lam = random_candidates(n, seed=3)
    args = (
        problem,
        weights,
        X.transpose(2, 1, 0),
        modes.transpose(2, 1, 0),
        lam.transpose(1, 2, 0),
    )
    exact, fewer, default = (
        fast_energy(40, 4)(*args),
        fast_energy(12, 4)(*args),
        fast_energy(12, 1)(*args),
    )
    np.testing.assert_allclose(default.penetration, exact.penetration, atol=1e-4)
    np.testing.assert_allclose(default.clearance_shortfall, exact.clearance_shortfall, atol=1e-4)
    # The separating-axis search never overestimates a clearance.
    assert np.all(
        np.asarray(fewer.clearance_shortfall) >= np.asarray(exact.clearance_shortfall) - 1e-12
    )


def test_segment_convex_distance_matches_dense_sampling():
    """Ellipse-segment signed distance against dense sampling of both (apart) and the
    closed form for a segment through the ellipse's centre (overlapping)."""
    a, b = 0.06, 0.04
    shape = planar_shapes.Ellipse(jnp.asarray(a), jnp.asarray(b))
    rng = np.random.default_rng(1)
    p0 = rng.uniform(-0.15, 0.15, (120, 2))
    p1 = p0 + rng.uniform(-0.1, 0.1, (120, 2))
    d = chain_geometry.segment_shape_distance(shape, p0[:, 0], p0[:, 1], p1[:, 0], p1[:, 1], 30)
    # Sampling error: chord sag of the sampled curves, (spacing)^2 / (8 radius) < 1e-6 m.
    t = np.linspace(0, 1, 401)[:, None]
    u = np.linspace(0, 2 * np.pi, 2001)
    boundary = np.stack([a * np.cos(u), b * np.sin(u)], 1)
    for k in range(120):
        pts = p0[k] + t * (p1[k] - p0[k])
        inside = np.any((pts[:, 0] / a) ** 2 + (pts[:, 1] / b) ** 2 < 1)
        if inside:
            assert d[k] < 0
            continue
        dense = np.min(np.linalg.norm(pts[:, None] - boundary[None], axis=2))
        assert d[k] == pytest.approx(dense, abs=2e-5)
        assert d[k] <= dense + 1e-9  # never above the true distance (sampling is above too)
    # A segment along the major axis through the centre: depth = the minor semi axis b.
    deep = chain_geometry.segment_shape_distance(shape, -0.01, 0.0, 0.01, 0.0, 30)
    assert float(deep) == pytest.approx(-b, abs=1e-7)


def test_disc_rolling_reproduces_the_closed_form():
    """Rolling a fingertip of radius r round a disc of radius R: after an arc s the
    contact parameter grows by s / R and the fingertip turns by s (1/R + 1/r)."""
    R, r = 0.05, 0.012
    shape = planar_shapes.Disc(jnp.asarray(R))
    s = 0.013
    u0 = jnp.asarray([0.3])
    u1 = chain_geometry.advance(shape, u0, s)
    turned = chain_geometry.wrap(
        chain_geometry.normal_angle(shape, u1) - chain_geometry.normal_angle(shape, u0)
    )
    assert float(u1[0] - u0[0]) == pytest.approx(s / R, rel=1e-12)
    assert float(turned[0] + s / r) == pytest.approx(s * (1 / R + 1 / r), rel=1e-12)


def test_ellipse_advance_matches_arc_length():
    a, b = 0.06, 0.04
    shape = planar_shapes.Ellipse(jnp.asarray(a), jnp.asarray(b))
    u0 = jnp.linspace(-3.0, 3.0, 13)
    ds = 0.01
    arc = jax.vmap(lambda u: planar_shapes.arc_length(shape, u))
    for substeps, tolerance in ((1, 2e-7), (4, 1e-9)):  # RK4: error ~ h^4 per unit length
        u1 = chain_geometry.advance(shape, u0, ds, substeps=substeps)
        np.testing.assert_allclose(arc(u1) - arc(u0), ds, atol=tolerance)


def test_counter_rng_is_uniform_and_reproducible():
    counter = jnp.arange(200_000, dtype=jnp.uint32)
    u = np.asarray(counter_rng.uniform(7, counter))
    assert 0 < u.min() and u.max() < 1
    hist, _ = np.histogram(u, bins=20, range=(0, 1))
    assert np.all(np.abs(hist / 10_000 - 1) < 0.05)
    z = np.asarray(counter_rng.normal(7, counter[:100_000], jnp.float64))
    assert abs(z.mean()) < 0.02 and abs(z.std() - 1) < 0.02
    assert np.array_equal(u, np.asarray(counter_rng.uniform(7, counter)))
    other = np.asarray(counter_rng.uniform(8, counter))
    assert abs(np.corrcoef(u, other)[0, 1]) < 0.01
    m = np.asarray(counter_rng.integers(3, counter, 3))
    assert set(np.unique(m)) == {0, 1, 2}


def test_replica_exchange_permutes_states():
    C, K, n = 16, 2, 1
    rng = np.random.default_rng(0)
    X = jnp.asarray(rng.normal(size=(K, n, C)))
    energy = jnp.asarray(rng.uniform(0, 1, C))
    state = chain_annealer.ChainState(
        X,
        jnp.zeros((K, n, C), jnp.int32),
        energy,
        jnp.zeros((K + 1, 2, C)),
        X,
        jnp.zeros((K, n, C), jnp.int32),
        energy,
        jnp.zeros(C, jnp.int32),
        jnp.zeros(C, jnp.int32),
    )
    partner = chain_annealer.exchange_partners(C, 4, 0)
    assert np.all(partner[partner] == np.arange(C))  # an involution
    temperatures = jnp.asarray(np.resize([1.0, 2.0, 4.0, 8.0], C))
    out = chain_annealer.replica_exchange(
        state, temperatures, jnp.asarray(partner), jnp.uint32(1), 0
    )
    assert sorted(np.asarray(out.energy)) == sorted(np.asarray(energy))
    moved = np.asarray(out.energy) != np.asarray(energy)
    assert moved.any()
    # Each moved chain took exactly its partner's state.
    np.testing.assert_array_equal(
        np.asarray(out.X)[:, :, moved], np.asarray(X)[:, :, partner[moved]]
    )
    np.testing.assert_array_equal(out.best_energy, state.best_energy)


@pytest.mark.slow  # two float64 compilations of the block (about a minute)
def test_a_block_run_for_its_first_iterations_only_equals_a_shorter_block():
    """``anneal_block(..., active=k)`` (one executable for the calibration's single
    iteration and the full blocks) ends where a block of just those ``k`` iterations
    does, its trace repeating the last energy after them."""
    scene, _, _, _, _, problem = setup("three-arms-ellipse")
    n = len(scene.agents)
    X, modes, lam = random_candidates(n, chains=8, scale=0.001)
    X, modes = np.moveaxis(X, 0, -1).transpose(1, 0, 2), np.moveaxis(modes, 0, -1)
    modes = modes.transpose(1, 0, 2).astype(np.int32)
    lam = np.moveaxis(lam, 0, -1)
    weights = default_weights()
    options = chain_annealer.EnergyOptions()
    state = chain_annealer.start(problem, weights, X, modes, lam, options)
    B, k = 6, 2
    temperatures = jnp.asarray([1e3, 1.0, 0.5, 0.1, 0.0, 0.0])
    scales = jnp.full((B,), 0.004)

    def block(temperatures, scales, active):
        return chain_annealer.anneal_block(
            problem, weights, state, jnp.uint32(7), jnp.int32(0), temperatures,
            jnp.ones(8), scales, jnp.asarray(0.2), jnp.int32(2), 2, options, active,
        )  # fmt: skip

    short_state, short_trace = block(temperatures[:k], scales[:k], None)
    long_state, long_trace = block(temperatures, scales, jnp.int32(k))
    for a, b in zip(short_state, long_state, strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    np.testing.assert_array_equal(long_trace[:k], short_trace)
    np.testing.assert_array_equal(long_trace[k:], np.broadcast_to(short_trace[-1], (B - k, 8)))
    full_state, _ = block(temperatures, scales, jnp.int32(B))
    assert int(np.sum(full_state.accepted)) > int(np.sum(long_state.accepted)) > 0
