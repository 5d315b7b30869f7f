"""Contact-force QP and force-closure margin against independent solvers."""

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import qpsolvers  # noqa: E402
from hypothesis import assume, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from scipy.spatial import ConvexHull, QhullError  # noqa: E402

from kernels.modes import ROLL, SLIDE  # noqa: E402
from kernels.planar import contact as planar_contact  # noqa: E402
from reconfig.forces import contact_forces as forces  # noqa: E402

F_MIN, F_MAX = 0.1, 50.0


def disc_grasp(angles, radius=0.05):
    """Grasp matrix of point contacts on a disc at the given polar angles."""
    angles = np.asarray(angles, float)
    normals = np.stack([np.cos(angles), np.sin(angles)], 1)
    G = np.array(planar_contact.grasp_matrix(radius * normals, normals))
    return G, normals


def reference_qp(G, w_ext, mu, modes, slip):
    """The same QP written out independently and solved by DAQP through qpsolvers."""
    n = len(mu)
    rows, bounds = [], []
    A_eq, b_eq = [G], [-w_ext]
    for i in range(n):
        t, nn = 2 * i, 2 * i + 1
        if modes[i] == SLIDE:
            row = np.zeros(2 * n)
            row[t], row[nn] = 1.0, mu[i] * slip[i]
            A_eq.append(row[None])
            b_eq.append([0.0])
        else:
            for sign in (1.0, -1.0):
                row = np.zeros(2 * n)
                row[t], row[nn] = sign, mu[i]
                rows.append(row)
                bounds.append(0.0)
        row = np.zeros(2 * n)
        row[nn] = 1.0
        rows.append(row)
        bounds.append(-F_MIN)
        rows.append(-row)
        bounds.append(F_MAX)
    return qpsolvers.solve_qp(
        np.eye(2 * n),
        np.zeros(2 * n),
        np.array(rows),
        np.array(bounds),
        np.concatenate(A_eq),
        np.concatenate([np.ravel(b) for b in b_eq]),
        solver="daqp",
    )


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.floats(0, 2 * np.pi), min_size=3, max_size=4),
    st.floats(0.3, 1.0),
    st.lists(st.sampled_from([0, 1, 2]), min_size=4, max_size=4),
    st.floats(-3, 3),
    st.floats(-3, 3),
    st.floats(-0.1, 0.1),
)
def test_force_qp_matches_second_solver_and_its_own_post_check(angles, mu, modes, fx, fy, tau):
    # Two fingertips at one point cannot happen (they would collide); there the reference
    # QP's degenerate constraint rows (two sliding contacts with the same normal) make
    # its solver return forces that break its own sliding law, so no oracle exists.
    gaps = np.abs(np.angle(np.exp(1j * (np.subtract.outer(angles, angles)))))
    assume(np.all(gaps[np.triu_indices(len(angles), 1)] > 1e-3))
    n = len(angles)
    G, _ = disc_grasp(angles)
    w_ext = np.array([fx, fy, tau])
    mu_all = np.full(n, mu)
    modes = np.array(modes[:n])
    slip = np.where(np.arange(n) % 2 == 0, 1.0, -1.0)
    solution = forces.solve_contact_forces(G, w_ext, mu_all, modes, slip, F_MIN, F_MAX)
    reference = reference_qp(G, w_ext, mu_all, modes, slip)
    if reference is None:
        assert not solution.solved
        return
    assert solution.solved, solution.message
    f = solution.forces
    # Equilibrium checked by hand: sum of world forces and torques about the centre.
    _, normals = disc_grasp(angles)
    tangents = np.stack([-normals[:, 1], normals[:, 0]], 1)
    world = f[:, :1] * tangents + f[:, 1:] * normals
    points = 0.05 * normals
    torque = np.sum(points[:, 0] * world[:, 1] - points[:, 1] * world[:, 0])
    assert np.linalg.norm(np.concatenate([world.sum(0), [torque]]) + w_ext) < 1e-8
    for i in range(n):
        assert -f[i, 1] >= F_MIN - 1e-8
        if modes[i] == SLIDE:
            assert abs(f[i, 0] + mu * slip[i] * f[i, 1]) < 1e-8
        else:
            assert abs(f[i, 0]) <= -mu * f[i, 1] + 1e-8
    np.testing.assert_allclose(f.reshape(-1), reference, atol=1e-6)


def test_warm_started_path_agrees_with_cold_solves():
    qp = forces.ContactForceQP(3)
    mu = np.full(3, 0.6)
    modes = np.full(3, ROLL)
    slip = np.ones(3)
    for k in range(20):
        G, _ = disc_grasp([0.1 * k / 20, 2.1, 4.2])
        w_ext = np.array([0.2, -1.0 + 0.05 * k, 0.0])
        warm = qp.solve(G, w_ext, mu, modes, slip, F_MIN, F_MAX)
        cold = forces.solve_contact_forces(G, w_ext, mu, modes, slip, F_MIN, F_MAX)
        assert warm.solved and cold.solved
        np.testing.assert_allclose(warm.forces, cold.forces, atol=1e-6)


def test_infeasible_grasp_is_reported_not_solved():
    # Three contacts on one side of a disc cannot hold it against a pull away from them.
    G, _ = disc_grasp([0.0, 0.2, -0.2])
    mu = np.full(3, 0.3)
    solution = forces.solve_contact_forces(
        G, np.array([-5.0, 0.0, 0.0]), mu, np.full(3, ROLL), np.ones(3), F_MIN, F_MAX
    )
    assert solution.status == "infeasible"
    assert "no contact forces" in solution.message


def primitive_wrench_closure(G, mu):
    """Force closure by the classical test: the origin strictly inside the convex hull
    of the cone edges' unit wrenches (independent of the LP)."""
    n = len(mu)
    wrenches = []
    for i in range(n):
        for sign in (1.0, -1.0):
            f = np.zeros(2 * n)
            f[2 * i], f[2 * i + 1] = sign * mu[i], -1.0
            wrenches.append(G @ f)
    try:
        hull = ConvexHull(np.array(wrenches))
    except QhullError:
        return False  # flat: rank deficient
    # Inside iff every facet's offset is negative (normals point outward).
    return bool(np.all(hull.equations[:, -1] < -1e-9))


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0, 2 * np.pi), min_size=2, max_size=4), st.floats(0.05, 1.0))
def test_force_closure_margin_agrees_with_convex_hull_test(angles, mu):
    G, _ = disc_grasp(angles)
    # A disc's torque comes from friction only; use an ellipse-like offset so the
    # geometry is general: shift the contact points off the normals' common point.
    G[2] += 0.01 * G[0] - 0.02 * G[1]
    mu_all = np.full(len(angles), mu)
    closure = forces.force_closure(G, mu_all)
    hull_says = primitive_wrench_closure(G, mu_all)
    if abs(closure.margin) < 1e-6:
        return  # on the boundary: either verdict is a rounding question
    assert closure.closed == hull_says


def test_force_closure_known_cases():
    G, _ = disc_grasp([0.0, 2 * np.pi / 3, 4 * np.pi / 3])
    G[2] += 0.01 * G[0]
    assert forces.force_closure(G, np.full(3, 0.6)).closed
    G, _ = disc_grasp([0.0, 0.3, 0.6])
    assert not forces.force_closure(G, np.full(3, 0.6)).closed


def test_bad_grasp_matrix_shape_is_a_clear_error():
    with pytest.raises(forces.ReconfigError, match="expected"):
        forces.ContactForceQP(2).solve(
            np.zeros((3, 6)), np.zeros(3), np.ones(2), np.ones(2), np.ones(2), F_MIN, F_MAX
        )
