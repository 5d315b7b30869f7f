"""The friction margin of holding contacts (MODEL.md §4): the largest common margin is
checked against independent solvers (HiGHS feasibility LPs in the plane, SLSQP on the
round cone in space), the forces at that margin against a second QP solver, and the
usage arithmetic against plain NumPy."""

import jax

jax.config.update("jax_enable_x64", True)

import math  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import qpsolvers  # noqa: E402
import scipy.optimize  # noqa: E402

from kernels.modes import FIXED, ROLL, SLIDE  # noqa: E402
from reconfig.errors import ReconfigError  # noqa: E402
from reconfig.forces.contact_forces import ForceSolution  # noqa: E402
from reconfig.forces.holding_margin import (  # noqa: E402
    MARGIN_RESOLUTION,
    friction_usages,
    holding_friction,
    min_margins,
    solve_with_margin,
    world_friction_usages,
)
from reconfig.planar.forces import refine_segment_forces  # noqa: E402
from reconfig.spatial.forces import refine_spatial_segment  # noqa: E402
from tests.forces.test_refinement import (  # noqa: E402
    F_MAX,
    F_MIN,
    MU,
    random_spatial_problem,
    segment,
)

TARGET = 0.3


def planar_feasible(G, w_ext, mu, modes, slips, margin, f_min=F_MIN, f_max=F_MAX) -> bool:
    """Independent LP (HiGHS): forces with G f = -w_ext, holding contacts within
    ``|f_t| <= (1 - margin) mu (-f_n)``, sliding ones on their full-mu ray."""
    n = len(mu)
    A_ub, b_ub, A_eq, b_eq = [], [], [G], list(-w_ext)
    for i in range(n):
        t, nn = 2 * i, 2 * i + 1
        if modes[i] == SLIDE:
            row = np.zeros(2 * n)
            row[t], row[nn] = 1.0, mu[i] * slips[i]
            A_eq.append(row[None])
            b_eq.append(0.0)
        else:
            for sign in (1.0, -1.0):
                row = np.zeros(2 * n)
                row[t], row[nn] = sign, (1.0 - margin) * mu[i]
                A_ub.append(row)
                b_ub.append(0.0)
    bounds = [(None, None), (-f_max, -f_min)] * n
    result = scipy.optimize.linprog(
        np.zeros(2 * n),
        A_ub=np.array(A_ub),
        b_ub=np.array(b_ub),
        A_eq=np.concatenate(A_eq),
        b_eq=np.array(b_eq),
        bounds=bounds,
        method="highs",
    )
    return result.status == 0


def largest_planar_margin(G, w_ext, mu, modes, slips, **bounds) -> float:
    """The largest common margin in [0, 1) by bisection to 1e-7 on HiGHS LPs (-1 when
    even margin 0 is infeasible)."""
    if not planar_feasible(G, w_ext, mu, modes, slips, 0.0, **bounds):
        return -1.0
    low, high = 0.0, 1.0
    while high - low > 1e-7:
        middle = 0.5 * (low + high)
        if planar_feasible(G, w_ext, mu, modes, slips, middle, **bounds):
            low = middle
        else:
            high = middle
    return low


def planar_usages(forces, mu):
    return np.abs(forces[..., 0]) / (mu * -forces[..., 1])


def test_the_search_brackets_the_largest_margin_with_few_solves():
    calls = []

    def solve(margin, largest=0.123):
        calls.append(margin)
        status = "solved" if margin <= largest else "infeasible"
        return ForceSolution(status, np.zeros((1, 2)), 0.0, 0.0, 0.0)

    found = solve_with_margin(solve, TARGET)
    assert found.solved and 0.123 - MARGIN_RESOLUTION <= found.margin <= 0.123
    assert calls[:2] == [TARGET, 0.0]  # the target first, then the plain problem
    assert len(calls) <= 2 + math.ceil(math.log2(TARGET / MARGIN_RESOLUTION))
    calls.clear()
    assert solve_with_margin(solve, 0.1).margin == 0.1 and calls == [0.1]  # one solve
    never = solve_with_margin(lambda m: solve(m, largest=-1.0), TARGET)
    assert never.status == "infeasible" and never.margin == 0.0
    with pytest.raises(ReconfigError, match=r"target_margin must be a number in \[0, 1\)"):
        solve_with_margin(solve, 1.0)


def test_planar_forces_use_at_most_the_target_share_of_friction_when_the_grasp_allows():
    poses, points, normals, G, w_ext = segment()
    steps = len(poses)
    modes = np.tile([ROLL, SLIDE, FIXED], (steps, 1))
    slips = np.ones((steps, 3))
    plain = refine_segment_forces(G, w_ext, MU, modes, slips, F_MIN, F_MAX)
    kept = refine_segment_forces(G, w_ext, MU, modes, slips, F_MIN, F_MAX, target_margin=TARGET)
    assert plain.solved and kept.solved, kept.reason
    holding = modes != SLIDE
    # Without a margin the holding contacts sit on their cones' edges; with it, at most
    # 70% of the friction, where the independent LP says the grasp allows that margin.
    assert np.max(planar_usages(plain.forces, MU)[holding]) > 0.999
    for k in range(steps):
        assert largest_planar_margin(G[k], w_ext[k], MU, modes[k], slips[k]) >= TARGET
    assert np.all(kept.margins == TARGET)
    assert np.max(planar_usages(kept.forces, MU)[holding]) <= 1.0 - TARGET + 1e-8
    sliding = ~holding
    np.testing.assert_allclose(  # sliding contacts stay on the full-mu ray
        kept.forces[..., 0][sliding], (-MU[1] * slips * kept.forces[..., 1])[sliding], atol=1e-8
    )
    assert np.all(kept.equilibrium_residuals <= 1e-8)
    # The forces are the minimum-norm ones at that margin: a second solver agrees.
    for k in range(steps):
        other = refine_segment_forces(
            G[k : k + 1],
            w_ext[k : k + 1],
            holding_friction(MU, modes[k], TARGET),
            modes[k : k + 1],
            slips[k : k + 1],
            F_MIN,
            F_MAX,
            "quadprog",
        )
        np.testing.assert_allclose(kept.forces[k], other.forces[0], atol=1e-6)
    # Margin 0 is the plain problem.
    zero = refine_segment_forces(G, w_ext, MU, modes, slips, F_MIN, F_MAX, target_margin=0.0)
    np.testing.assert_array_equal(zero.forces, plain.forces)


def test_planar_margin_below_the_target_is_the_largest_that_holds():
    _, _, _, G, w_ext = segment(steps=4, push=(-3.6, 1.5, -0.045))
    modes, slips = np.full((4, 3), ROLL), np.ones((4, 3))
    f_max = 4.0  # a tight normal bound leaves little friction to spare
    result = refine_segment_forces(G, w_ext, MU, modes, slips, F_MIN, f_max, target_margin=TARGET)
    assert result.solved, result.reason
    largest = [
        largest_planar_margin(G[k], w_ext[k], MU, modes[k], slips[k], f_max=f_max) for k in range(4)
    ]
    assert min(largest) < TARGET, "the case must not admit the target"
    for k in range(4):
        expected = min(largest[k], TARGET)
        assert expected - MARGIN_RESOLUTION - 1e-6 <= result.margins[k] <= expected + 1e-6
        usage = planar_usages(result.forces[k], MU)
        assert np.max(usage) <= 1.0 - result.margins[k] + 1e-7


def spatial_largest_margin(G, w_ext, mu):
    """The largest common margin on the round cone by SLSQP over (f, s), from several
    starts (None when it finds no feasible point)."""
    n = len(mu)
    scale = np.r_[1.0, 1.0, 1.0, np.full(3, 1.0 / np.max(np.abs(G[3:])))]
    A, b = scale[:, None] * G, -scale * w_ext

    def cone(x):
        f, s = x[:-1].reshape(n, 3), x[-1]
        return ((1.0 - s) * mu * f[:, 2]) ** 2 - f[:, 0] ** 2 - f[:, 1] ** 2

    best = None
    rng = np.random.default_rng(0)
    for _ in range(6):
        start = np.r_[rng.normal(0, 1, 3 * n), 0.0]
        start[2 : 3 * n : 3] = -rng.uniform(1, 10, n)
        result = scipy.optimize.minimize(
            lambda x: -x[-1],
            start,
            method="SLSQP",
            bounds=[(None, None), (None, None), (-F_MAX, -F_MIN)] * n + [(0.0, 0.99)],
            constraints=[
                {"type": "eq", "fun": lambda x: A @ x[:-1] - b},
                {"type": "ineq", "fun": cone},
            ],
            options={"ftol": 1e-12, "maxiter": 1000},
        )
        feasible = np.linalg.norm(A @ result.x[:-1] - b) < 1e-7 and np.min(cone(result.x)) > -1e-7
        if feasible and (best is None or result.x[-1] > best):
            best = float(result.x[-1])
    return best


@pytest.mark.parametrize("seed", range(6))
def test_spatial_margin_agrees_with_an_independent_nonlinear_oracle(seed):
    G, w_ext, mu = random_spatial_problem(seed)
    modes, slips = np.full((1, 3), ROLL), np.zeros((1, 3, 2))
    result = refine_spatial_segment(
        G[None], w_ext[None], mu, modes, slips, F_MIN, F_MAX, "daqp", target_margin=TARGET
    )
    oracle = spatial_largest_margin(G, w_ext, mu)
    if oracle is None:
        assert not result.solved
        return
    assert result.solved, result.reason
    expected = min(oracle, TARGET)
    margin = float(result.margins[0])
    assert expected - MARGIN_RESOLUTION - 1e-5 <= margin <= expected + 1e-5
    f = result.forces[0]
    usage = np.hypot(f[:, 0], f[:, 1]) / (mu * -f[:, 2])
    assert np.max(usage) <= 1.0 - margin + 1e-7
    assert np.linalg.norm(G @ f.reshape(-1) + w_ext) <= 1e-8


def test_usages_and_step_margins_match_plain_arithmetic():
    rng = np.random.default_rng(3)
    mu = np.array([0.5, 0.8, 0.0])
    contact = rng.normal(size=(4, 3, 3))
    contact[..., 2] = -np.abs(contact[..., 2]) - 0.1
    contact[:, 2, :2] = 0.0  # frictionless contact with no tangential force: usage 0
    expected = np.zeros((4, 3))
    expected[:, :2] = np.hypot(contact[..., :2, 0], contact[..., :2, 1]) / (
        mu[:2] * -contact[..., :2, 2]
    )
    np.testing.assert_allclose(friction_usages(contact, mu), expected)
    # The same forces in the world: a random rotation per contact, z -> the normal.
    normals = np.zeros((4, 3, 3))
    world = np.zeros((4, 3, 3))
    for k in range(4):
        for i in range(3):
            R = np.linalg.qr(rng.normal(size=(3, 3)))[0]
            normals[k, i] = R[:, 2]
            world[k, i] = R @ contact[k, i]
    np.testing.assert_allclose(world_friction_usages(world, normals, mu), expected, atol=1e-12)
    modes = np.array([[ROLL, SLIDE, FIXED]] * 4)
    np.testing.assert_allclose(min_margins(expected, modes), 1.0 - expected[:, [0, 2]].max(1))
    pulling = contact.copy()
    pulling[0, 2, 0] = 1.0  # a tangential force with no friction to carry it
    assert friction_usages(pulling, mu)[0, 2] == np.inf
    np.testing.assert_allclose(holding_friction(mu, modes[0], 0.25), [0.375, 0.8, 0.0])


def test_a_bad_target_is_rejected_before_any_solve():
    _, _, _, G, w_ext = segment(steps=2)
    modes, slips = np.full((2, 3), ROLL), np.ones((2, 3))
    with pytest.raises(ReconfigError, match="target_margin"):
        refine_segment_forces(G, w_ext, MU, modes, slips, F_MIN, F_MAX, target_margin=-0.1)
    assert qpsolvers  # the second solver of the tests above is installed


def test_the_hosts_friction_check_is_the_kernels_law():
    from kernels.planar import contact as planar_contact
    from reconfig.forces.contact_forces import friction_violations

    rng = np.random.default_rng(5)
    forces = rng.normal(size=(200, 2))
    mu = rng.uniform(0.0, 1.0, 200)
    modes = rng.integers(0, 3, 200)
    slips = rng.choice([-1.0, 0.0, 1.0], 200)
    kernel = jax.vmap(planar_contact.friction_violation)(forces, mu, modes, slips)
    np.testing.assert_allclose(friction_violations(forces, mu, modes, slips), kernel, atol=1e-15)


def test_the_annealers_generators_span_the_shrunken_cone_and_keep_the_sliding_ray():
    import jax.numpy as jnp

    from kernels.planar import contact as planar_contact
    from kernels.spatial import force_feasibility as spatial_ff

    mu, holding = jnp.float64(0.6), jnp.float64(0.42)  # (1 - 0.3) mu
    for mode in (FIXED, ROLL):
        E = np.asarray(planar_contact.friction_generators(mu, mode, 1.0, holding))
        np.testing.assert_allclose(E, [[holding, -holding], [-1.0, -1.0]])
        E = np.asarray(spatial_ff.pyramid_generators(mu, mode, np.zeros(2), holding))
        np.testing.assert_allclose(np.hypot(E[0], E[1]), holding)  # edges on the shrunk cone
        np.testing.assert_allclose(E[2], -1.0)
    E = np.asarray(planar_contact.friction_generators(mu, SLIDE, -1.0, holding))
    np.testing.assert_allclose(E, [[-mu, -mu], [-1.0, -1.0]])  # the Coulomb ray, full mu
    slip = np.array([0.6, 0.8])
    E = np.asarray(spatial_ff.pyramid_generators(mu, SLIDE, slip, holding))
    np.testing.assert_allclose(E[:2].T, np.tile(mu * slip, (4, 1)))
    # A slide that does not slip holds like a fixed contact, in both worlds.
    np.testing.assert_allclose(
        planar_contact.friction_generators(mu, SLIDE, 0.0, holding),
        planar_contact.friction_generators(mu, FIXED, 0.0, holding),
    )
    np.testing.assert_allclose(
        spatial_ff.pyramid_generators(mu, SLIDE, np.zeros(2), holding),
        spatial_ff.pyramid_generators(mu, FIXED, np.zeros(2), holding),
    )
