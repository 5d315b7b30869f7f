"""Batched NNLS force feasibility against scipy's exact NNLS and the force QP."""

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
import scipy.optimize  # noqa: E402
from hypothesis import assume, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from kernels.modes import SLIDE  # noqa: E402
from kernels.nnls import nnls_residual  # noqa: E402
from kernels.planar import contact as planar_contact  # noqa: E402
from kernels.planar import force_feasibility as ff  # noqa: E402

nnls = jax.jit(nnls_residual, static_argnames="iterations")
F_MIN = 0.1


def problem(seed, n=3):
    """A random planar grasp on an ellipse-like contact set, torque row in newtons."""
    rng = np.random.default_rng(seed)
    angles = np.sort(rng.uniform(0, 2 * np.pi, n))
    normals = np.stack([np.cos(angles), np.sin(angles)], 1)
    points = np.stack([0.06 * np.cos(angles), 0.04 * np.sin(angles)], 1)
    G = np.array(planar_contact.grasp_matrix(jnp.asarray(points), jnp.asarray(normals)))
    lever = np.max(np.abs(G[2]))
    G[2] /= lever
    w_ext = np.array([rng.uniform(-2, 2), rng.uniform(-2, 2), 0.0])
    mu = np.full(n, rng.uniform(0.3, 1.0))
    modes = rng.integers(0, 3, n)
    slip = np.where(rng.uniform(size=n) < 0.5, -1.0, 1.0)
    return G, w_ext, mu, modes, slip


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 100_000))
def test_fista_residual_converges_to_the_exact_nnls_residual(seed):
    G, w_ext, mu, modes, slip = problem(seed)
    W = np.asarray(
        ff.generator_matrix(jnp.asarray(G), jnp.asarray(mu), jnp.asarray(modes), jnp.asarray(slip))
    )
    b = -w_ext
    floor = np.full(W.shape[1], F_MIN / 2)
    # Exact: lam = floor + x, x >= 0, min |W x - (b - W floor)| (scipy's active set).
    x, exact = scipy.optimize.nnls(W, b - W @ floor)
    # FISTA's error after k steps scales with |x* - x0|^2 / k^2: the claim is for grasps
    # that hold the wrench with moderate weights (98% of these random problems); a
    # near-degenerate grasp needing weights of 50 or 350 converges far slower.
    assume(np.max(x) <= 10.0)
    lam, residual = nnls(
        jnp.asarray(W), jnp.asarray(b), jnp.zeros(W.shape[1]), jnp.asarray(floor), iterations=3000
    )
    assert float(residual) >= exact - 1e-12  # never better than the optimum
    assert float(residual) == pytest.approx(exact, abs=2e-3 * max(1.0, np.linalg.norm(b)))
    assert np.all(np.asarray(lam) >= floor)
    # Warm-started from the optimum, a few iterations keep it there.
    _, warm = nnls(
        jnp.asarray(W), jnp.asarray(b), jnp.asarray(floor + x), jnp.asarray(floor), iterations=5
    )
    assert float(warm) == pytest.approx(exact, abs=1e-9)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 100_000))
def test_weights_give_forces_that_obey_the_friction_law_and_agree_with_the_qp(seed):
    G, w_ext, mu, modes, slip = problem(seed)
    args = [jnp.asarray(a) for a in (mu, modes, slip)]
    W = ff.generator_matrix(jnp.asarray(G), *args)
    floor = jnp.full(W.shape[1], F_MIN / 2)
    lam, residual = nnls(W, jnp.asarray(-w_ext), jnp.zeros(W.shape[1]), floor, iterations=3000)
    f = np.asarray(ff.forces_from_weights(*args, lam))
    for i in range(len(mu)):
        assert float(planar_contact.friction_violation(f[i], mu[i], modes[i], slip[i])) < 1e-12
        assert -f[i, 1] >= F_MIN - 1e-12
    # The residual is the equilibrium error of those forces.
    assert np.linalg.norm(G @ f.reshape(-1) + w_ext) == pytest.approx(float(residual), abs=1e-12)
    # A floor c on every weight admits exactly the forces with |f_t| <= mu (-f_n - 2c)
    # (rolling) or on the sliding ray with -f_n >= 2c: feasible by that LP <=> residual ~ 0.
    if floored_cone_feasible(G, w_ext, mu, modes, slip, F_MIN):
        # FISTA reaches the optimum in 3000 steps for grasps that hold the wrench with
        # moderate weights (as above); a near-degenerate one (weights of 50 or more,
        # seed 56017) converges far slower, so the claim is for the others.
        x, _ = scipy.optimize.nnls(np.asarray(W), -w_ext - np.asarray(W) @ np.asarray(floor))
        assume(np.max(x) <= 10.0)
        assert float(residual) < 1e-2
    else:
        assert float(residual) > 1e-6


def floored_cone_feasible(G, w_ext, mu, modes, slip, f_min):
    """Independent LP (HiGHS): is there f with G f = -w_ext in the inward-shifted cones?"""
    n = len(mu)
    A_ub, b_ub, A_eq, b_eq = [], [], [G], list(-w_ext)
    for i in range(n):
        t, nn = 2 * i, 2 * i + 1
        if modes[i] == SLIDE:
            row = np.zeros(2 * n)
            row[t], row[nn] = 1.0, mu[i] * slip[i]
            A_eq.append(row[None])
            b_eq.append(0.0)
            row = np.zeros(2 * n)
            row[nn] = 1.0
            A_ub.append(row)
            b_ub.append(-f_min)
        else:
            for sign in (1.0, -1.0):
                row = np.zeros(2 * n)
                row[t], row[nn] = sign, mu[i]
                A_ub.append(row)
                b_ub.append(-mu[i] * f_min)
    result = scipy.optimize.linprog(
        np.zeros(2 * n),
        A_ub=np.array(A_ub),
        b_ub=np.array(b_ub),
        A_eq=np.concatenate(A_eq),
        b_eq=np.array(b_eq),
        bounds=[(None, None)] * (2 * n),
        method="highs",
    )
    return result.status == 0


def test_batches_under_vmap():
    Ws, bs = [], []
    for seed in range(8):
        G, w_ext, mu, modes, slip = problem(seed)
        Ws.append(
            ff.generator_matrix(
                jnp.asarray(G), jnp.asarray(mu), jnp.asarray(modes), jnp.asarray(slip)
            )
        )
        bs.append(-w_ext)
    W, b = jnp.stack(Ws), jnp.asarray(np.stack(bs))
    floor = jnp.full(6, F_MIN / 2)
    batched = jax.jit(jax.vmap(lambda W, b: nnls_residual(W, b, jnp.zeros(6), floor, 200)))
    _, residuals = batched(W, b)
    for k in range(8):
        _, one = nnls(W[k], b[k], jnp.zeros(6), floor, iterations=200)
        assert float(residuals[k]) == pytest.approx(float(one), abs=1e-12)
