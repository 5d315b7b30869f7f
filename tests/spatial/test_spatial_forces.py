"""Spatial contact forces: the grasp matrix, the inscribed pyramid's generators and NNLS
check, the exact-cone refinement with modes and torque limits, and the force-closure
margin, each checked against an independent computation (direct sums, SciPy's LP and
NNLS, clarabel's interior-point SOCP, closed forms)."""

import math

import clarabel
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.optimize
import scipy.sparse

import reconfig  # noqa: F401  (turns on float64)
from kernels.modes import FIXED, ROLL, SLIDE
from kernels.nnls import nnls_residual
from kernels.spatial import force_feasibility as sff
from reconfig.errors import ReconfigError
from reconfig.spatial import forces as spatial_forces

FIXED, ROLL, SLIDE = FIXED, ROLL, SLIDE
F_MIN, F_MAX = 0.1, 50.0
SQRT2 = math.sqrt(2.0)


# ----------------------------------------------------------------------- problem builders


def frame_with_normal(normal, spin):
    """(3, 3) contact frame, columns x, y, z (world), z = ``normal``, turned ``spin`` rad
    about it."""
    z = normal / np.linalg.norm(normal)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    c, s = math.cos(spin), math.sin(spin)
    return np.stack([c * x + s * y, -s * x + c * y, z], axis=1)


def numpy_grasp(points, frames):
    """(6, 3n) grasp matrix column by column with np.cross (no hat matrix)."""
    columns = []
    for p, C in zip(points, frames, strict=True):
        for j in range(3):
            columns.append(np.concatenate([C[:, j], np.cross(p, C[:, j])]))
    return np.stack(columns, axis=1)


def ellipsoid_contacts(directions, semi_axes):
    """Points (from the centre) and outward unit normals on an ellipsoid where the rays
    along ``directions`` leave it."""
    axes = np.asarray(semi_axes, float)
    d = directions / np.linalg.norm(directions, axis=1, keepdims=True)
    points = d / np.linalg.norm(d / axes, axis=1, keepdims=True)
    normals = points / axes**2
    return points, normals / np.linalg.norm(normals, axis=1, keepdims=True)


def random_grasp(seed, n, spread=1.0):
    """Contacts on a random ellipsoid (or sphere) near a regular arrangement (``spread``
    scales it: 1 surrounds the object, small bunches the contacts on one cap), random
    frames and mu, and a random weight with a small random moment."""
    rng = np.random.default_rng(seed)
    if n == 4:
        base = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float)
    else:
        angles = 2 * np.pi * np.arange(n) / n
        base = np.stack([np.cos(angles), np.sin(angles), np.zeros(n)], 1)
    base = base / np.linalg.norm(base, axis=1, keepdims=True)
    directions = base * spread + np.array([0.0, 0.0, -1.0]) * (1 - spread)
    directions = directions + rng.normal(0, 0.25, (n, 3))
    semi_axes = (
        np.full(3, 0.05) if seed % 2 == 0 else rng.uniform(0.03, 0.08, 3)
    )  # sphere or ellipsoid
    points, normals = ellipsoid_contacts(directions, semi_axes)
    frames = np.stack([frame_with_normal(nrm, rng.uniform(0, 2 * np.pi)) for nrm in normals])
    gravity = rng.normal(size=3)
    gravity *= rng.uniform(0.5, 5.0) / np.linalg.norm(gravity)  # m g, N
    w_ext = np.concatenate([gravity, rng.normal(0, 0.01, 3)])
    mu = rng.uniform(0.3, 1.0, n)
    return points, frames, numpy_grasp(points, frames), w_ext, mu


def clarabel_settings():
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = 1e-11
    settings.tol_feas = 1e-10
    return settings


def socp_oracle(G, w_ext, mu, modes, slips, f_min, f_max, torque_maps=None, max_torque=None):
    """The exact-cone force problem as an SOCP solved by clarabel: ``(status, f)`` with
    status "solved" or "infeasible". Moment rows divided by the largest lever arm (m)."""
    n = len(mu)
    lever = np.max(np.abs(G[3:]))
    scale = np.r_[np.ones(3), np.full(3, 1.0 / lever)]
    zero_rows, zero_rhs = [scale[:, None] * G], [-scale * w_ext]
    for i in range(n):
        if modes[i] == SLIDE:  # f_t + mu f_z s_hat = 0
            for axis in (0, 1):
                row = np.zeros(3 * n)
                row[3 * i + axis], row[3 * i + 2] = 1.0, mu[i] * slips[i][axis]
                zero_rows.append(row[None])
                zero_rhs.append([0.0])
    nonneg_rows, nonneg_rhs = [], []  # s = b - A f >= 0
    for i in range(n):
        row = np.zeros(3 * n)
        row[3 * i + 2] = 1.0
        nonneg_rows += [row, -row]  # -f_min - f_z >= 0, f_max + f_z >= 0
        nonneg_rhs += [-f_min, f_max]
    if torque_maps is not None:
        for i in range(n):
            for j in range(max_torque.shape[1]):
                row = np.zeros(3 * n)
                row[3 * i : 3 * i + 3] = torque_maps[i, j]
                nonneg_rows += [row, -row]
                nonneg_rhs += [max_torque[i, j]] * 2
    soc_rows = []
    for i in range(n):
        if modes[i] == SLIDE:
            continue
        block = np.zeros((3, 3 * n))  # s = (-mu f_z, f_x, f_y) in the second-order cone
        block[0, 3 * i + 2] = mu[i]
        block[1, 3 * i] = -1.0
        block[2, 3 * i + 1] = -1.0
        soc_rows.append(block)
    A_zero = np.concatenate(zero_rows)
    A = np.concatenate([A_zero, np.array(nonneg_rows), *soc_rows])
    b = np.concatenate([np.concatenate(zero_rhs), nonneg_rhs, np.zeros(3 * len(soc_rows))])
    cones = [clarabel.ZeroConeT(A_zero.shape[0]), clarabel.NonnegativeConeT(len(nonneg_rows))]
    cones += [clarabel.SecondOrderConeT(3)] * len(soc_rows)
    P = scipy.sparse.csc_matrix(np.eye(3 * n))
    solver = clarabel.DefaultSolver(
        P, np.zeros(3 * n), scipy.sparse.csc_matrix(A), b, cones, clarabel_settings()
    )
    solution = solver.solve()
    if solution.status == clarabel.SolverStatus.PrimalInfeasible:
        return "infeasible", None
    assert solution.status == clarabel.SolverStatus.Solved, solution.status
    return "solved", np.asarray(solution.x).reshape(n, 3)


def closure_socp(G, mu):
    """The exact-cone force-closure margin as an SOCP solved by clarabel."""
    n = len(mu)
    variables = 3 * n + 1
    A_zero = np.zeros((7, variables))
    A_zero[:6, : 3 * n] = G
    A_zero[6, 2 : 3 * n : 3] = -1.0
    b_zero = np.zeros(7)
    b_zero[6] = n
    nonneg = []
    for i in range(n):
        row = np.zeros(variables)
        row[3 * i + 2], row[-1] = 1.0, 1.0  # s = -f_z - d >= 0
        nonneg.append(row)
    soc = []
    for i in range(n):
        block = np.zeros((3, variables))  # (-mu f_z - sqrt(1 + mu^2) d, f_x, f_y)
        block[0, 3 * i + 2], block[0, -1] = mu[i], math.sqrt(1 + mu[i] ** 2)
        block[1, 3 * i], block[2, 3 * i + 1] = -1.0, -1.0
        soc.append(block)
    A = np.concatenate([A_zero, np.array(nonneg), *soc])
    b = np.concatenate([b_zero, np.zeros(n + 3 * n)])
    cones = [clarabel.ZeroConeT(7), clarabel.NonnegativeConeT(n)]
    cones += [clarabel.SecondOrderConeT(3)] * n
    q = np.zeros(variables)
    q[-1] = -1.0
    solver = clarabel.DefaultSolver(
        scipy.sparse.csc_matrix((variables, variables)),
        q,
        scipy.sparse.csc_matrix(A),
        b,
        cones,
        clarabel_settings(),
    )
    solution = solver.solve()
    assert solution.status == clarabel.SolverStatus.Solved, solution.status
    return float(solution.x[-1])


# ----------------------------------------------------------------------- grasp matrix


def test_grasp_matrix_maps_forces_to_the_direct_force_and_moment_sums():
    rng = np.random.default_rng(0)
    n = 4
    points = rng.normal(0, 0.05, (n, 3))
    frames = np.stack([frame_with_normal(rng.normal(size=3), rng.uniform(0, 6)) for _ in range(n)])
    forces = rng.normal(0, 2, (n, 3))
    G = np.asarray(sff.grasp_matrix(jnp.asarray(points), jnp.asarray(frames)))
    world = np.einsum("ijk,ik->ij", frames, forces)  # C_i f_i
    direct = np.concatenate([world.sum(0), np.cross(points, world).sum(0)])
    np.testing.assert_allclose(G @ forces.reshape(-1), direct, atol=1e-13)
    assert G.shape == (6, 3 * n)
    single = sff.grasp_matrix(jnp.asarray(points, jnp.float32), jnp.asarray(frames, jnp.float32))
    assert single.dtype == jnp.float32


# ----------------------------------------------------------------------- pyramid generators


@pytest.mark.parametrize("mode", [FIXED, ROLL])
def test_pyramid_generators_are_the_inscribed_pyramids_edges_on_the_exact_cone(mode):
    rng = np.random.default_rng(mode)
    for mu in (0.3, 0.62, 1.0):
        E = np.asarray(sff.pyramid_generators(jnp.float64(mu), jnp.int32(mode), jnp.zeros(2)))
        assert E.shape == (3, 4)
        np.testing.assert_allclose(E[2], -1.0)
        np.testing.assert_allclose(np.abs(E[:2]), mu / SQRT2)  # on both pyramid faces
        np.testing.assert_allclose(np.hypot(E[0], E[1]), mu)  # on the exact cone
        assert len({(np.sign(x), np.sign(y)) for x, y in E[:2].T}) == 4  # four corners
        lam = rng.exponential(size=(200, 4)) * (rng.random((200, 4)) < 0.7)
        forces = lam @ E.T
        bound = -mu * forces[:, 2] / SQRT2 + 1e-12
        assert np.all(np.abs(forces[:, 0]) <= bound) and np.all(np.abs(forces[:, 1]) <= bound)
        # ... and they span the whole pyramid: SciPy's NNLS rebuilds any force in it.
        for _ in range(20):
            f_z = -rng.uniform(0.1, 3)
            target = np.array([*rng.uniform(-1, 1, 2) * -mu * f_z / SQRT2, f_z])
            weights, residual = scipy.optimize.nnls(E, target)
            assert residual < 1e-12


def test_sliding_generators_put_the_force_on_the_cone_along_the_slip():
    mu, slip = 0.7, np.array([math.cos(2.1), math.sin(2.1)])
    E = np.asarray(sff.pyramid_generators(jnp.float64(mu), jnp.int32(SLIDE), jnp.asarray(slip)))
    np.testing.assert_allclose(E, np.tile([[mu * slip[0]], [mu * slip[1]], [-1.0]], 4))
    modes = jnp.array([ROLL, SLIDE, FIXED])
    mus = jnp.array([0.4, mu, 0.9])
    slips = jnp.array([[1.0, 0.0], slip, [0.0, 1.0]])
    lam = jnp.array([0.5, 0.0, 1.0, 2.0, 0.3, 0.3, 0.4, 0.1, 0.0, 0.0, 0.0, 1.5])
    forces = np.asarray(sff.forces_from_weights(mus, modes, slips, lam))
    np.testing.assert_allclose(forces[1], 1.1 * np.array([mu * slip[0], mu * slip[1], -1.0]))
    np.testing.assert_allclose(forces[:, 2], -np.asarray(lam).reshape(3, 4).sum(1))
    c = 0.4 / SQRT2  # contact 0: weights on corners (+,+), (-,-), (+,-)
    np.testing.assert_allclose(forces[0, :2], [c * (0.5 + 0.0 - 1.0 + 2.0), c * (0.5 - 1.0 - 2.0)])
    # The generator matrix is the grasp matrix applied to those forces.
    points, frames, G, _, _ = random_grasp(3, 3)
    W = np.asarray(sff.generator_matrix(jnp.asarray(G), mus, modes, slips))
    np.testing.assert_allclose(W @ np.asarray(lam), G @ forces.reshape(-1), atol=1e-13)


_NNLS = jax.jit(nnls_residual, static_argnums=4)
_W = jax.jit(sff.generator_matrix)


def pyramid_lp_distance(W, b):
    """min over lam >= 0 of |W lam - b|_inf by SciPy's LP (0 exactly when feasible)."""
    k = W.shape[1]
    cost = np.zeros(k + 1)
    cost[-1] = 1.0
    ones = np.ones((W.shape[0], 1))
    A_ub = np.block([[W, -ones], [-W, -ones]])
    b_ub = np.concatenate([b, -b])
    result = scipy.optimize.linprog(
        cost, A_ub=A_ub, b_ub=b_ub, bounds=[(0, None)] * (k + 1), method="highs"
    )
    assert result.status == 0
    return float(result.fun)


def test_nnls_residual_vanishes_exactly_when_the_pyramid_lp_is_feasible():
    feasible = infeasible = 0
    for seed in range(24):
        spread = 0.3 + 0.7 * (seed % 4) / 3  # from contacts bunched on a cap to surrounding
        points, frames, G, w_ext, mu = random_grasp(100 + seed, 4, spread)
        modes = jnp.array([ROLL, FIXED, ROLL, SLIDE if seed % 3 == 0 else ROLL])
        angle = 0.7 * seed
        slips = jnp.array([[1.0, 0.0]] * 3 + [[math.cos(angle), math.sin(angle)]])
        lever = np.max(np.linalg.norm(points, axis=1))
        W = np.asarray(
            sff.moments_in_newtons(_W(jnp.asarray(G), jnp.asarray(mu), modes, slips), lever)
        )
        b = -np.asarray(sff.moments_in_newtons(jnp.asarray(w_ext), lever))
        np.testing.assert_allclose(W[3:] * lever, np.asarray(_W(G, mu, modes, slips))[3:])
        distance = pyramid_lp_distance(W, b)
        lam, residual = _NNLS(jnp.asarray(W), jnp.asarray(b), jnp.zeros(16), 0.0, 20_000)
        residual = float(residual)
        assert np.all(np.asarray(lam) >= 0)
        # Any lam >= 0 has |W lam - b|_2 >= the LP's smallest |W lam - b|_inf.
        assert residual >= distance - 1e-9
        if distance < 1e-9:
            feasible += 1
            assert residual < 1e-6 * np.linalg.norm(b), (seed, residual)
        else:
            infeasible += 1
            assert distance > 1e-3 * np.linalg.norm(b), (seed, distance)  # not borderline
    assert feasible >= 5 and infeasible >= 5, (feasible, infeasible)


# ----------------------------------------------------------------------- exact-cone refinement


def assert_same_optimum(solution, oracle, G, w_ext):
    assert solution.solved, solution.reason
    np.testing.assert_allclose(solution.forces, oracle, atol=1e-6)
    cost, oracle_cost = 0.5 * np.sum(solution.forces**2), 0.5 * np.sum(oracle**2)
    assert abs(cost - oracle_cost) <= 1e-7 * max(1.0, oracle_cost)
    assert np.linalg.norm(G @ solution.forces.reshape(-1) + w_ext) <= 1e-8


@pytest.mark.parametrize("seed", range(10))
def test_exact_cone_refinement_matches_clarabels_socp(seed):
    n = 3 + seed % 2
    points, frames, G, w_ext, mu = random_grasp(seed, n)
    rng = np.random.default_rng(1000 + seed)
    modes = np.full(n, ROLL)
    modes[0] = FIXED
    slips = np.zeros((n, 2))
    if seed >= 5:  # mixed modes: one contact slides along a random direction
        modes[1] = SLIDE
        angle = rng.uniform(0, 2 * np.pi)
        slips[1] = (math.cos(angle), math.sin(angle))
    status, oracle = socp_oracle(G, w_ext, mu, modes, slips, F_MIN, F_MAX)
    solution = spatial_forces.refine_spatial_forces(G, w_ext, mu, modes, slips, F_MIN, F_MAX)
    assert solution.status == status, solution.reason
    if status == "infeasible":
        return
    assert_same_optimum(solution, oracle, G, w_ext)
    f = solution.forces
    rolling = modes != SLIDE
    assert np.all(np.hypot(f[rolling, 0], f[rolling, 1]) <= -mu[rolling] * f[rolling, 2] + 1e-9)
    sliding = ~rolling
    np.testing.assert_allclose(
        f[sliding, :2], -(mu[sliding] * f[sliding, 2])[:, None] * slips[sliding], atol=1e-9
    )
    assert solution.cone_violation <= 1e-9


def test_a_binding_torque_limit_matches_clarabel_and_changes_the_answer():
    points, frames, G, w_ext, mu = random_grasp(3, 4)
    modes, slips = np.full(4, ROLL), np.zeros((4, 2))
    rng = np.random.default_rng(7)
    torque_maps = rng.normal(0, 0.3, (4, 2, 3))  # N m per N, contact-frame forces
    free = spatial_forces.refine_spatial_forces(G, w_ext, mu, modes, slips, F_MIN, F_MAX)
    assert free.solved, free.reason
    tau_free = np.einsum("ilk,ik->il", torque_maps, free.forces)
    max_torque = np.full((4, 2), np.inf)
    max_torque[0, 0] = 0.6 * abs(tau_free[0, 0])
    max_torque[2] = 10.0  # finite, not binding
    status, oracle = socp_oracle(
        G,
        w_ext,
        mu,
        modes,
        slips,
        F_MIN,
        F_MAX,
        torque_maps,
        np.where(np.isinf(max_torque), 1e6, max_torque),
    )
    limited = spatial_forces.refine_spatial_forces(
        G, w_ext, mu, modes, slips, F_MIN, F_MAX, torque_maps=torque_maps, max_torque=max_torque
    )
    assert status == "solved"
    assert_same_optimum(limited, oracle, G, w_ext)
    tau = np.einsum("ilk,ik->il", torque_maps, limited.forces)
    np.testing.assert_allclose(abs(tau[0, 0]), max_torque[0, 0], rtol=1e-7)  # it binds
    assert limited.torque_violation <= 1e-8
    assert np.sum(limited.forces**2) > np.sum(free.forces**2) + 1e-6


def test_infeasible_problems_are_reported_by_both_solvers():
    normals = np.array([[1.0, 0.0, 0.0], [math.cos(0.3), math.sin(0.3), 0.0]])
    points = 0.05 * normals
    frames = np.stack([frame_with_normal(nrm, 0.4) for nrm in normals])
    G = numpy_grasp(points, frames)
    pull = np.array([-5.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # pulls away from both contacts
    mu, modes, slips = np.full(2, 0.5), np.full(2, ROLL), np.zeros((2, 2))
    assert socp_oracle(G, pull, mu, modes, slips, F_MIN, F_MAX)[0] == "infeasible"
    solution = spatial_forces.refine_spatial_forces(G, pull, mu, modes, slips, F_MIN, F_MAX)
    assert solution.status == "infeasible" and "no contact forces" in solution.reason
    # Too heavy for the normal-force cap: feasible at f_max = 50 N, not at 5 N.
    points, frames, G, w_ext, mu = random_grasp(2, 4)
    heavy = 8.0 * w_ext
    modes, slips = np.full(4, ROLL), np.zeros((4, 2))
    assert socp_oracle(G, heavy, mu, modes, slips, F_MIN, F_MAX)[0] == "solved"
    assert socp_oracle(G, heavy, mu, modes, slips, F_MIN, 5.0)[0] == "infeasible"
    capped = spatial_forces.refine_spatial_forces(G, heavy, mu, modes, slips, F_MIN, 5.0)
    assert capped.status == "infeasible", capped.reason


def test_segment_reports_its_first_failing_step_and_solves_the_others():
    points, frames, G, w_ext, mu = random_grasp(2, 4)
    steps = 4
    scale = np.array([1.0, 2.0, 8.0, 1.5])  # step 2 is too heavy for f_max = 5 N
    w_steps = scale[:, None] * w_ext
    modes = np.full((steps, 4), ROLL)
    modes[:, 3] = SLIDE
    slips = np.zeros((steps, 4, 2))
    slips[:, 3] = (0.0, 1.0)
    result = spatial_forces.refine_spatial_segment(
        np.stack([G] * steps), w_steps, mu, modes, slips, F_MIN, 5.0
    )
    expected = [socp_oracle(G, w, mu, modes[0], slips[0], F_MIN, 5.0) for w in w_steps]
    assert [e[0] for e in expected] == ["solved", "solved", "infeasible", "solved"]
    assert result.status == "infeasible" and result.first_failure == 2
    assert result.reason.startswith("step 2 of 4")
    assert result.statuses == ("solved", "solved", "infeasible", "solved")
    for k in (0, 1, 3):
        np.testing.assert_allclose(result.forces[k], expected[k][1], atol=1e-6)
    assert np.all(result.equilibrium_residuals[[0, 1, 3]] <= 1e-8)
    with pytest.raises(ReconfigError, match="slip_steps has shape"):
        spatial_forces.refine_spatial_segment(
            np.stack([G] * steps), w_steps, mu, modes, slips[:, :, :1], F_MIN, 5.0
        )


def test_bad_modes_and_slips_are_rejected_with_a_clear_message():
    points, frames, G, w_ext, mu = random_grasp(0, 3)
    with pytest.raises(ReconfigError, match="FIXED, ROLL or SLIDE"):
        spatial_forces.refine_spatial_forces(G, w_ext, mu, [0, 1, 7], np.zeros((3, 2)), 0.1, 5)
    with pytest.raises(ReconfigError, match="unit 2-vectors"):
        spatial_forces.refine_spatial_forces(
            G, w_ext, mu, [SLIDE, 1, 1], np.full((3, 2), 0.5), 0.1, 5
        )
    with pytest.raises(ReconfigError, match="both torque_maps and max_torque"):
        spatial_forces.refine_spatial_forces(
            G, w_ext, mu, [1, 1, 1], np.zeros((3, 2)), 0.1, 5, torque_maps=np.zeros((3, 2, 3))
        )


# ----------------------------------------------------------------------- force closure


def equator_grasp(angles_degrees, mu_value=0.5, radius=0.05):
    angles = np.radians(angles_degrees)
    normals = np.stack([np.cos(angles), np.sin(angles), np.zeros(len(angles))], 1)
    frames = np.stack([frame_with_normal(nrm, 0.3) for nrm in normals])
    return numpy_grasp(radius * normals, frames), np.full(len(angles), mu_value)


def test_three_contacts_at_120_degrees_on_a_sphere_are_in_force_closure():
    mu = 0.5
    G, mus = equator_grasp([0, 120, 240], mu)
    closure = spatial_forces.spatial_force_closure(G, mus)
    # Frictionless, the normals all pass through the centre and lie in one plane: they
    # span only the equator's two force directions and no moment at all.
    normal_columns = G[:, 2::3]
    np.testing.assert_allclose(normal_columns[3:], 0.0, atol=1e-15)
    assert np.linalg.matrix_rank(normal_columns) == 2
    # With friction, the vertical tangential forces give the horizontal moments and the
    # horizontal ones the vertical moment: full rank.
    assert closure.rank == 6
    # The pure squeeze (1 N along every normal) is internal and sits on every cone's
    # axis, at mu / sqrt(1 + mu^2) from its surface; no internal force can do better,
    # since each contact's distance is at most mu h_i / sqrt(1 + mu^2) and the smallest
    # h_i is at most the mean, 1 N.
    assert closure.margin == pytest.approx(mu / math.sqrt(1 + mu**2), abs=1e-8)
    assert closure.closed and closure.wrench_dimension == 6
    assert closure.margin == pytest.approx(closure_socp(G, mus), abs=1e-7)


def test_two_antipodal_contacts_cannot_resist_a_twist_about_their_axis():
    G, mus = equator_grasp([0, 180], 0.8)
    closure = spatial_forces.spatial_force_closure(G, mus)
    assert closure.rank == 5  # no moment about the axis through both contacts
    assert np.allclose(np.array([0, 0, 0, 1.0, 0, 0]) @ G, 0.0)
    assert not closure.closed
    assert closure.margin == pytest.approx(0.8 / math.sqrt(1 + 0.8**2), abs=1e-8)


@pytest.mark.parametrize("mu", [0.3, 0.5, 1.0])
def test_margin_of_a_half_ring_grasp_matches_its_closed_form(mu):
    # Contacts at 0, 90 and 180 degrees on the equator. By the grasp's two mirror
    # symmetries (x -> -x swaps contacts 0 and 2; z -> -z) a best internal force is
    # planar and symmetric: contact 1 pushes with h1 along -y, contacts 0 and 2 squeeze
    # with h0 = (3 - h1) / 2 and each carry h1 / 2 of friction along +y. The margin
    # max min(mu h0 - h1 / 2, mu h1) / sqrt(1 + mu^2) is at h1 = 3 mu / (3 mu + 1).
    G, mus = equator_grasp([0, 90, 180], mu)
    closure = spatial_forces.spatial_force_closure(G, mus)
    expected = 3 * mu**2 / ((3 * mu + 1) * math.sqrt(1 + mu**2))
    assert closure.rank == 6 and closure.closed
    assert closure.margin == pytest.approx(expected, abs=1e-8)


@pytest.mark.parametrize("seed", range(4))
def test_margin_of_random_grasps_matches_clarabels_socp(seed):
    points, frames, G, w_ext, mu = random_grasp(50 + seed, 3 + seed % 2, 0.4 + 0.2 * seed)
    closure = spatial_forces.spatial_force_closure(G, mu)
    oracle = closure_socp(G, mu)
    assert closure.margin == pytest.approx(oracle, abs=1e-7)
    assert closure.margin <= oracle + 1e-9  # the achieved margin never overstates it


@pytest.mark.parametrize("seed", range(5))
def test_a_polished_guess_gives_clarabels_optimum_and_a_wrong_one_falls_back(seed):
    """Along a segment each solve first polishes the last answer: a neighbouring
    problem's optimum certifies without any QP, a far one falls back to the cutting
    planes, and both end at the SOCP's optimum."""
    n = 3
    points, frames, G, w_ext, mu = random_grasp(seed, n)
    modes, slips = np.full(n, ROLL), np.zeros((n, 2))
    status, oracle = socp_oracle(G, w_ext, mu, modes, slips, F_MIN, F_MAX)
    if status == "infeasible":
        pytest.skip("an infeasible grasp has no optimum to guess")
    # The neighbour: the same grasp under a wrench 0.1% larger.
    near = spatial_forces.refine_spatial_forces(G, 1.001 * w_ext, mu, modes, slips, F_MIN, F_MAX)
    assert near.solved
    warm = spatial_forces.refine_spatial_forces(
        G, w_ext, mu, modes, slips, F_MIN, F_MAX, guess=near.forces
    )
    assert warm.solved and warm.rounds == 0, (warm.rounds, warm.reason)
    assert_same_optimum(warm, oracle, G, w_ext)
    wrong = np.random.default_rng(seed).normal(0.0, 5.0, (n, 3))
    cold = spatial_forces.refine_spatial_forces(
        G, w_ext, mu, modes, slips, F_MIN, F_MAX, guess=wrong
    )
    assert cold.solved and cold.rounds >= 1
    assert_same_optimum(cold, oracle, G, w_ext)
