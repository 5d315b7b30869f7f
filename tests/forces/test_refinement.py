"""Force refinement along a segment, QP backends, joint-torque maps and the exact-cone QP,
checked against independent arithmetic and independent solvers."""

import jax

jax.config.update("jax_enable_x64", True)

import math  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import qpsolvers  # noqa: E402
import scipy.optimize  # noqa: E402

from kernels.modes import FIXED, ROLL, SLIDE  # noqa: E402
from kernels.planar import arm as planar_arm  # noqa: E402
from kernels.planar import contact as planar_contact  # noqa: E402
from reconfig.errors import ReconfigError  # noqa: E402
from reconfig.forces.cone_qp import solve_cone_qp  # noqa: E402
from reconfig.forces.qp_backends import (  # noqa: E402
    ProxSuiteBackend,
    QPBackend,
    QpsolversBackend,
    make_backend,
)
from reconfig.planar.forces import refine_segment_forces, torque_maps_from  # noqa: E402
from tests import scenes  # noqa: E402

F_MIN, F_MAX = 0.1, 50.0
FIXED, ROLL, SLIDE = FIXED, ROLL, SLIDE
SEMI_AXES = (0.06, 0.04)
CONTACTS = (1.5708, -2.7153, -0.4263)  # examples/three-arms-ellipse.toml
MU = np.full(3, 0.6)


# ----------------------------------------------------------------------- planar set-up


def ellipse_contacts(pose, parameters=CONTACTS, semi_axes=SEMI_AXES):
    """World contact points and outward unit normals on an ellipse at ``pose`` (NumPy)."""
    a, b = semi_axes
    t = np.asarray(parameters, float)
    local = np.stack([a * np.cos(t), b * np.sin(t)], 1)
    normal = np.stack([b * np.cos(t), a * np.sin(t)], 1)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    R = np.array([[c, -s], [s, c]])
    return pose[:2] + local @ R.T, normal @ R.T


def segment(steps=9, push=(-0.6, 0.25, -0.004)):
    """An ellipse turning 0.3 rad and sliding 2 cm, contacts at fixed parameters, and a
    table-like external wrench that changes a little along the way."""
    poses = np.stack(
        [np.linspace(0.0, 0.02, steps), np.full(steps, 0.30), np.linspace(0, 0.3, steps)], 1
    )
    points, normals, G = [], [], []
    for pose in poses:
        p, nrm = ellipse_contacts(pose)
        points.append(p)
        normals.append(nrm)
        G.append(np.asarray(planar_contact.grasp_matrix(p - pose[:2], nrm)))
    fraction = np.linspace(0, 1, steps)[:, None]
    w_ext = np.asarray(push) * (1.0 + 0.3 * fraction)
    return poses, np.stack(points), np.stack(normals), np.stack(G), w_ext


def world_equilibrium(forces, points, normals, com, w_ext):
    """|sum of world forces and moments about the COM + w_ext|, from the contact forces,
    points and normals alone (no grasp matrix)."""
    tangents = np.stack([-normals[:, 1], normals[:, 0]], 1)
    world = forces[:, :1] * tangents + forces[:, 1:] * normals
    lever = points - com
    torque = np.sum(lever[:, 0] * world[:, 1] - lever[:, 1] * world[:, 0])
    return np.linalg.norm(np.concatenate([world.sum(0), [torque]]) + w_ext)


def arms_and_configurations(poses, points, normals):
    """The three arms of the example scene, their IK along the segment (fingertips
    touching the contacts, pointing at them), float64."""
    specs = [scenes.arm("top", 90), scenes.arm("left", 210), scenes.arm("right", 330)]
    arms = [
        planar_arm.planar_arm(
            s["base"], s["links"], s["joint_limits"], s["tip_radius"], s["link_radius"], np.float64
        )
        for s in specs
    ]
    q_steps = np.zeros((len(poses), 3, 3))
    for i, arm in enumerate(arms):
        q_ref = np.array([0.0, 1.0, 0.5])
        for k in range(len(poses)):
            centre = points[k, i] + float(arm.tip_radius) * normals[k, i]
            direction = centre - np.asarray(arm.base[:2])
            target = np.array([*centre, math.atan2(direction[1], direction[0])])
            q, residual = planar_arm.inverse_kinematics_3r(arm, target, q_ref)
            assert float(residual) < 1e-9
            q_steps[k, i] = q_ref = np.asarray(q)
    return arms, q_steps


def torques_by_kernel(arms, q_steps, forces, points, normals):
    """(K+1, n, L) actuator torques from kernels.planar.arm.joint_torques."""
    tau = np.zeros(q_steps.shape)
    for k in range(q_steps.shape[0]):
        for i, arm in enumerate(arms):
            t = np.array([-normals[k, i, 1], normals[k, i, 0]])
            f_world = forces[k, i, 0] * t + forces[k, i, 1] * normals[k, i]
            tau[k, i] = planar_arm.joint_torques(arm, q_steps[k, i], f_world, points[k, i])
    return tau


def rolling(steps):
    return np.full((steps, 3), ROLL), np.ones((steps, 3))


# ------------------------------------------------------------------- planar refinement


def test_refined_forces_are_in_equilibrium_and_obey_each_mode():
    poses, points, normals, G, w_ext = segment()
    steps = len(poses)
    modes = np.tile([ROLL, SLIDE, FIXED], (steps, 1))
    modes[::3, 2] = SLIDE  # two contacts slide at every third step
    slip = np.ones((steps, 3))
    result = refine_segment_forces(G, w_ext, MU, modes, slip, F_MIN, F_MAX)
    assert result.solved, result.reason
    assert result.reason == "" and result.first_failure is None
    assert result.forces.shape == (steps, 3, 2)
    assert result.statuses == ("solved",) * steps and len(result.solvers) == steps
    assert np.all(result.solve_times_s > 0) and np.all(result.equilibrium_residuals <= 1e-8)
    for k in range(steps):
        f = result.forces[k]
        assert np.linalg.norm(G[k] @ f.reshape(-1) + w_ext[k]) <= 1e-8
        assert world_equilibrium(f, points[k], normals[k], poses[k, :2], w_ext[k]) <= 1e-8
        assert np.all(-f[:, 1] >= F_MIN - 1e-8) and np.all(-f[:, 1] <= F_MAX + 1e-8)
        for i in range(3):
            if modes[k, i] == SLIDE:
                assert abs(f[i, 0] + MU[i] * slip[k, i] * f[i, 1]) <= 1e-8
            else:
                assert abs(f[i, 0]) <= -MU[i] * f[i, 1] + 1e-8


@pytest.mark.parametrize("second", ["daqp", "quadprog"])
def test_proxsuite_and_a_second_solver_agree_on_the_optimum(second):
    _, _, _, G, w_ext = segment()
    modes, slip = rolling(len(G))
    modes[:, 2] = SLIDE
    native = refine_segment_forces(G, w_ext, MU, modes, slip, F_MIN, F_MAX)
    other = refine_segment_forces(G, w_ext, MU, modes, slip, F_MIN, F_MAX, second)
    assert native.solved and other.solved
    assert native.solvers[0] == "proxsuite" and set(other.solvers) == {second}
    np.testing.assert_allclose(native.forces, other.forces, atol=1e-6)


class Recording(QPBackend):
    """A DAQP backend that records every call's ``warm`` flag."""

    name = "recording"

    def __init__(self):
        super().__init__()
        self.inner = QpsolversBackend("daqp")
        self.warm = []

    def solve(self, H, g, A, b, C, lower, upper, warm=False):
        self.warm.append(warm)
        x = self.inner.solve(H, g, A, b, C, lower, upper)
        return self._report(self.inner.status, self.inner.detail, x)


def test_one_backend_object_serves_the_segment_warm_started_after_the_first_step():
    _, _, _, G, w_ext = segment(steps=5)
    backend = Recording()
    result = refine_segment_forces(G, w_ext, MU, *rolling(5), F_MIN, F_MAX, backend)
    assert result.solved and result.solvers == ("recording",) * 5
    assert backend.warm == [False, True, True, True, True]
    native = ProxSuiteBackend()
    refine_segment_forces(G, w_ext, MU, *rolling(5), F_MIN, F_MAX, native)
    qp_object = native._qp
    refine_segment_forces(G, w_ext, MU, *rolling(5), F_MIN, F_MAX, native)
    assert native._qp is qp_object  # same size: updated in place, never rebuilt


def test_an_infeasible_step_is_reported_with_its_index_not_raised():
    _, _, _, G, w_ext = segment(steps=6)
    w_ext = w_ext.copy()
    w_ext[3] = [0.0, 0.0, 20.0]  # 20 N m: beyond what 50 N normal forces can resist
    result = refine_segment_forces(G, w_ext, MU, *rolling(6), F_MIN, F_MAX)
    assert result.status == "infeasible" and result.first_failure == 3
    assert result.reason.startswith("step 3 of 6") and "no contact forces" in result.reason
    assert result.statuses[3] == "infeasible"
    assert [s for k, s in enumerate(result.statuses) if k != 3] == ["solved"] * 5
    for backend in ("daqp", "quadprog"):
        other = refine_segment_forces(G, w_ext, MU, *rolling(6), F_MIN, F_MAX, backend)
        assert other.status == "infeasible" and other.first_failure == 3


# ---------------------------------------------------------------------- joint torques


def test_torque_maps_match_kernel_joint_torques_at_the_contact_point():
    poses, points, normals, _, _ = segment(steps=4)
    arms, q_steps = arms_and_configurations(poses, points, normals)
    maps = torque_maps_from(arms, q_steps, points, normals)
    assert maps.shape == (4, 3, 3, 2)
    forces = np.random.default_rng(3).normal(size=(4, 3, 2))
    mapped = np.einsum("kilc,kic->kil", maps, forces)
    np.testing.assert_allclose(
        mapped, torques_by_kernel(arms, q_steps, forces, points, normals), atol=1e-12
    )
    # Not the fingertip centre: a tangential force has a moment r f_t about it.
    centre = np.asarray(planar_arm.tip_pose(arms[0], q_steps[0, 0])[:2])
    at_centre = planar_arm.joint_torques(arms[0], q_steps[0, 0], np.array([1.0, 0.0]), centre)
    at_point = planar_arm.joint_torques(arms[0], q_steps[0, 0], np.array([1.0, 0.0]), points[0, 0])
    assert np.max(np.abs(np.asarray(at_centre) - np.asarray(at_point))) > 1e-3
    # A stacked PlanarArm gives the same maps as the list.
    stacked = jax.tree_util.tree_map(lambda *x: np.stack(x), *arms)
    np.testing.assert_array_equal(torque_maps_from(stacked, q_steps, points, normals), maps)


def test_torque_limits_are_respected_and_a_binding_limit_changes_the_answer():
    poses, points, normals, G, w_ext = segment()
    arms, q_steps = arms_and_configurations(poses, points, normals)
    maps = torque_maps_from(arms, q_steps, points, normals)
    modes, slip = rolling(len(G))
    free = refine_segment_forces(G, w_ext, MU, modes, slip, F_MIN, F_MAX)
    tau_free = torques_by_kernel(arms, q_steps, free.forces, points, normals)
    # Limit the joint that works hardest to 70% of its unlimited peak; others unlimited.
    k, i, j = np.unravel_index(np.argmax(np.abs(tau_free)), tau_free.shape)
    limits = np.full((3, 3), np.inf)
    limits[i, j] = 0.7 * abs(tau_free[k, i, j])
    limited = refine_segment_forces(
        G, w_ext, MU, modes, slip, F_MIN, F_MAX, torque_limits=limits, torque_maps=maps
    )
    assert limited.solved, limited.reason
    tau = torques_by_kernel(arms, q_steps, limited.forces, points, normals)
    assert np.all(np.abs(tau) <= limits + 1e-8)
    assert abs(abs(tau[k, i, j]) - limits[i, j]) <= 1e-6  # the limit binds
    assert np.max(np.abs(limited.forces[k] - free.forces[k])) > 1e-3
    for s, f in zip(limited.steps, limited.forces, strict=True):
        assert s.equilibrium_residual <= 1e-8 and s.torque_violation <= 1e-8
        assert np.all(np.abs(f[:, 0]) <= -MU * f[:, 1] + 1e-8)
    daqp = refine_segment_forces(
        G, w_ext, MU, modes, slip, F_MIN, F_MAX, "daqp", torque_limits=limits, torque_maps=maps
    )
    np.testing.assert_allclose(daqp.forces, limited.forces, atol=1e-6)
    # Limits no forces can meet: infeasible, and the reason names the torque limits.
    tiny_limits = np.full((3, 3), 1e-4)
    tiny = refine_segment_forces(
        G, w_ext, MU, modes, slip, F_MIN, F_MAX, torque_limits=tiny_limits, torque_maps=maps
    )
    assert tiny.status == "infeasible" and tiny.first_failure == 0
    assert "joint-torque limits" in tiny.reason


# ------------------------------------------------------------------------ bad input


def test_unknown_backend_is_a_clear_error_listing_the_allowed_names():
    _, _, _, G, w_ext = segment(steps=2)
    with pytest.raises(ReconfigError, match="unknown QP backend 'gurobi'") as info:
        refine_segment_forces(G, w_ext, MU, *rolling(2), F_MIN, F_MAX, "gurobi")
    for name in ("'proxsuite'", *(repr(s) for s in qpsolvers.available_solvers)):
        assert name in str(info.value)
    with pytest.raises(ReconfigError, match="unknown QP backend"):
        QpsolversBackend("proxsuite-but-misspelt")
    with pytest.raises(ReconfigError, match="unknown QP backend"):
        solve_cone_qp(np.zeros((6, 3)), np.zeros(6), [0.5], 0.1, 1.0, "nope")


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(G_steps=np.zeros((2, 3, 5))), "G_steps has shape"),
        (dict(w_ext_steps=np.zeros((3, 3))), "w_ext_steps has shape"),
        (dict(mu=[0.5, -0.1, 0.5]), "mu must be >= 0"),
        (dict(modes_steps=np.full((2, 3), 7)), "FIXED, ROLL or SLIDE"),
        (dict(modes_steps=np.full((2, 3), SLIDE), slip_steps=np.zeros((2, 3))), "slip_steps"),
        (dict(f_min=-1.0), "f_min"),
        (dict(f_max=0.05), "f_max must be > f_min"),
        (dict(torque_limits=np.ones((3, 3))), "give both"),
        (dict(torque_limits=-np.ones((3, 3)), torque_maps=np.zeros((2, 3, 3, 2))), "> 0 N m"),
        (dict(torque_limits=np.ones((3, 3)), torque_maps=np.zeros((2, 3, 2, 2))), "torque_maps"),
        (dict(G_steps=np.full((2, 3, 6), np.nan)), "finite"),
    ],
)
def test_bad_input_is_rejected_before_any_solve(change, message):
    _, _, _, G, w_ext = segment(steps=2)
    backend = Recording()
    modes, slip = rolling(2)
    arguments = dict(G_steps=G, w_ext_steps=w_ext, mu=MU, modes_steps=modes, slip_steps=slip)
    arguments.update(f_min=F_MIN, f_max=F_MAX, backend=backend)
    arguments.update(change)
    with pytest.raises(ReconfigError, match=message):
        refine_segment_forces(**arguments)
    assert backend.warm == []  # nothing was solved


def test_backends_reject_malformed_qps_and_survive_solver_trouble():
    with pytest.raises(ReconfigError, match="C has shape"):
        QpsolversBackend("daqp").solve(
            np.eye(2), np.zeros(2), np.zeros((0, 2)), np.zeros(0), np.ones((1, 3)), [0.0], [1.0]
        )
    with pytest.raises(ReconfigError, match="lower <= upper"):
        ProxSuiteBackend().solve(
            np.eye(2), np.zeros(2), np.zeros((0, 2)), np.zeros(0), np.ones((1, 2)), [1.0], [0.0]
        )
    # x <= 1 and x >= 2 at once: every backend says infeasible and returns None.
    C, lower, upper = np.array([[1.0], [-1.0]]), np.full(2, -np.inf), np.array([1.0, -2.0])
    for name in ("proxsuite", "daqp", "quadprog", "piqp"):
        backend = make_backend(name)
        x = backend.solve(np.eye(1), np.zeros(1), np.zeros((0, 1)), np.zeros(0), C, lower, upper)
        assert x is None and backend.status == "infeasible", name


# --------------------------------------------------------------- spatial exact cone


def hat(p):
    return np.array([[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]], [-p[1], p[0], 0.0]])


def contact_frame(normal, twist):
    """Columns x, y, z: z the outward normal, x turned by ``twist`` about it."""
    z = normal / np.linalg.norm(normal)
    helper = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    c, s = math.cos(twist), math.sin(twist)
    return np.stack([c * x + s * y, -s * x + c * y, z], 1)


def spatial_grasp(normals, twists, radius=0.05):
    """G (6, 3n) of point contacts on a sphere centred at the COM (MODEL.md §4)."""
    blocks = []
    for normal, twist in zip(normals, twists, strict=True):
        C = contact_frame(normal, twist)
        blocks.append(np.vstack([C, hat(radius * normal / np.linalg.norm(normal)) @ C]))
    return np.concatenate(blocks, 1)


def random_spatial_problem(seed):
    rng = np.random.default_rng(seed)
    azimuth, elevation = rng.uniform(0, 2 * np.pi, 3), rng.uniform(-0.6, 0.6, 3)
    normals = np.stack(
        [
            np.cos(elevation) * np.cos(azimuth),
            np.cos(elevation) * np.sin(azimuth),
            np.sin(elevation),
        ],
        1,
    )
    G = spatial_grasp(normals, rng.uniform(0, np.pi, 3))
    w_ext = np.concatenate([rng.normal(0, 1, 3), rng.normal(0, 0.02, 3)])
    return G, w_ext, np.full(3, 0.5)


def polyhedral_qp(G, w_ext, mu, faces, inscribed, f_min=F_MIN, f_max=F_MAX):
    """The force QP with a ``faces``-face pyramid (inscribed in or circumscribing the
    exact cone; face normals at angles ``2 pi k / faces``, so 4 faces circumscribing is
    ``|f_x|, |f_y| <= -mu f_z``), written out independently and solved by quadprog;
    None if infeasible."""
    n = len(mu)
    angles = 2 * np.pi * np.arange(faces) / faces
    shrink = math.cos(math.pi / faces) if inscribed else 1.0
    rows, h = [], []
    for i in range(n):
        for angle in angles:
            row = np.zeros(3 * n)
            row[3 * i : 3 * i + 3] = (math.cos(angle), math.sin(angle), mu[i] * shrink)
            rows.append(row)
            h.append(0.0)
        row = np.zeros(3 * n)
        row[3 * i + 2] = 1.0
        rows += [row, -row]
        h += [-f_min, f_max]
    return qpsolvers.solve_qp(
        np.eye(3 * n), np.zeros(3 * n), np.array(rows), np.array(h), G, -w_ext, solver="quadprog"
    )


def nonlinear_oracle(G, w_ext, mu, start):
    """The exact-cone problem by SLSQP with the smooth cone ``mu^2 f_z^2 >= |f_t|^2``
    (``f_z <= -f_min < 0`` by the bounds), torque rows scaled to newtons."""
    n = len(mu)
    scale = np.r_[1.0, 1.0, 1.0, np.full(3, 1.0 / np.max(np.abs(G[3:])))]
    A, b = scale[:, None] * G, -scale * w_ext

    def cone(f):
        f = f.reshape(n, 3)
        return mu**2 * f[:, 2] ** 2 - f[:, 0] ** 2 - f[:, 1] ** 2

    def cone_jacobian(f):
        f = f.reshape(n, 3)
        J = np.zeros((n, 3 * n))
        for i in range(n):
            J[i, 3 * i : 3 * i + 3] = (-2 * f[i, 0], -2 * f[i, 1], 2 * mu[i] ** 2 * f[i, 2])
        return J

    result = scipy.optimize.minimize(
        lambda f: 0.5 * f @ f,
        start,
        jac=lambda f: f,
        method="SLSQP",
        bounds=[(None, None), (None, None), (-F_MAX, -F_MIN)] * n,
        constraints=[
            {"type": "eq", "fun": lambda f: A @ f - b, "jac": lambda f: A},
            {"type": "ineq", "fun": cone, "jac": cone_jacobian},
        ],
        options={"ftol": 1e-14, "maxiter": 500},
    )
    f = result.x.reshape(n, 3)
    assert np.linalg.norm(G @ result.x + w_ext) < 1e-9
    assert np.max(np.hypot(f[:, 0], f[:, 1]) + mu * f[:, 2]) < 1e-9
    return f


def exact_cone_checks(solution, G, w_ext, mu, tol=1e-9):
    f = solution.forces
    assert solution.solved, solution.reason
    assert np.linalg.norm(G @ f.reshape(-1) + w_ext) <= 1e-8
    assert np.all(np.hypot(f[:, 0], f[:, 1]) <= -mu * f[:, 2] + tol)
    assert np.all(-f[:, 2] >= F_MIN - 1e-8) and np.all(-f[:, 2] <= F_MAX + 1e-8)


def test_exact_cone_differs_from_the_pyramid_when_a_pyramid_corner_is_active():
    # Three contacts around a sphere's equator carry its weight; each contact frame is
    # turned 45 degrees about the normal, so the needed friction (vertical) points
    # along a diagonal of the 4-face pyramid: its corner is active.
    normals = np.array([[math.cos(a), math.sin(a), 0.0] for a in (0, 2 * np.pi / 3, 4 * np.pi / 3)])
    G = spatial_grasp(normals, np.full(3, np.pi / 4))
    weight = 0.3 * 9.81
    w_ext = np.array([0.0, 0.0, -weight, 0.0, 0.0, 0.0])
    mu = np.full(3, 0.5)
    for backend in ("daqp", "proxsuite"):
        exact = solve_cone_qp(G, w_ext, mu, F_MIN, F_MAX, backend)
        exact_cone_checks(exact, G, w_ext, mu)
        # Each contact carries a third of the weight with its friction on the cone.
        np.testing.assert_allclose(np.hypot(exact.forces[:, 0], exact.forces[:, 1]), weight / 3)
        np.testing.assert_allclose(-exact.forces[:, 2], weight / 3 / 0.5, rtol=1e-9)
    pyramid = polyhedral_qp(G, w_ext, mu, 4, inscribed=False).reshape(3, 3)
    for axis in (0, 1):  # the answer sits on the pyramid's corner
        np.testing.assert_allclose(np.abs(pyramid[:, axis]), 0.5 * -pyramid[:, 2], rtol=1e-9)
    assert np.max(np.abs(exact.forces - pyramid)) > 0.5  # the pyramid is 29% too light
    assert np.all(np.hypot(pyramid[:, 0], pyramid[:, 1]) > -mu * pyramid[:, 2] + 0.1)
    pure = solve_cone_qp(G, w_ext, mu, F_MIN, F_MAX, "daqp", polish=False)
    assert pure.solved and not pure.polished and pure.rounds >= 2 and pure.cuts >= 3
    np.testing.assert_allclose(pure.forces, exact.forces, atol=1e-6)


@pytest.mark.parametrize("seed", range(8))
def test_cone_qp_agrees_with_an_independent_nonlinear_oracle(seed):
    G, w_ext, mu = random_spatial_problem(seed)
    solution = solve_cone_qp(G, w_ext, mu, F_MIN, F_MAX, "daqp")
    inscribed = polyhedral_qp(G, w_ext, mu, 256, inscribed=True)
    circumscribed = polyhedral_qp(G, w_ext, mu, 256, inscribed=False)
    if circumscribed is None:  # even the outer pyramid is infeasible
        assert solution.status == "infeasible" and "no contact forces" in solution.reason
        return
    exact_cone_checks(solution, G, w_ext, mu)
    f = solution.forces
    # The exact optimum's cost lies between the outer and the inner polyhedral optima.
    assert 0.5 * circumscribed @ circumscribed <= 0.5 * np.sum(f**2) + 1e-9
    if inscribed is None:
        return
    assert 0.5 * np.sum(f**2) <= 0.5 * inscribed @ inscribed + 1e-9
    oracle = nonlinear_oracle(G, w_ext, mu, inscribed)
    np.testing.assert_allclose(f, oracle, atol=1e-6)
    # Pure cutting planes stop within tol of the cones; their forces are within about
    # sqrt(2 |f| tol) of the optimum (the last two cuts bracket the tangential direction).
    pure = solve_cone_qp(G, w_ext, mu, F_MIN, F_MAX, "daqp", polish=False)
    exact_cone_checks(pure, G, w_ext, mu)
    bound = 2 * math.sqrt(2 * np.max(np.abs(f)) * 1e-9)
    assert np.max(np.abs(pure.forces - oracle)) <= bound
    assert abs(np.sum(pure.forces**2) - np.sum(f**2)) <= 1e-7 * np.sum(f**2)


def test_cone_qp_reports_infeasible_and_unconverged_problems_and_bad_input():
    normals = np.array([[1.0, 0.0, 0.0], [math.cos(0.3), math.sin(0.3), 0.0]])
    G = spatial_grasp(normals, np.zeros(2))
    pull = np.array([-5.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # pulls away from both contacts
    mu = np.full(2, 0.3)
    solution = solve_cone_qp(G, pull, mu, F_MIN, F_MAX, "daqp")
    assert solution.status == "infeasible" and "no contact forces" in solution.reason
    G, w_ext, mu = random_spatial_problem(1)
    short = solve_cone_qp(G, w_ext, mu, F_MIN, F_MAX, "daqp", max_rounds=2, polish=False)
    assert short.status == "failed" and short.rounds == 2 and "not converged" in short.reason
    with pytest.raises(ReconfigError, match=r"G has shape \(6, 9\); expected \(6, 6\)"):
        solve_cone_qp(G, w_ext, mu[:2], F_MIN, F_MAX, "daqp")
    with pytest.raises(ReconfigError, match="tol"):
        solve_cone_qp(G, w_ext, mu, F_MIN, F_MAX, "daqp", tol=0.0)
    with pytest.raises(ReconfigError, match="max_rounds"):
        solve_cone_qp(G, w_ext, mu, F_MIN, F_MAX, "daqp", max_rounds=0)
