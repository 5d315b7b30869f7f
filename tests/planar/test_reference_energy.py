"""The chain kernel's energy against two independent references (float64).

``kernels.planar.chain.energy.chain_energy`` (JAX, chains on the last axis) must agree term by
term with ``benchmarks.numpy_energy`` (plain NumPy, chains on the leading axis) on every
example scene, and both with ``benchmarks.python_energy`` (pure Python, one candidate at
a time) on a few candidates. Candidates are random: X Gaussian (12 chains with a standard
deviation between 3 and 5 mm, 4 wide ones at 4 cm so that unreachable targets, joint
limits, penetrations and clearance margins are all hit), modes uniform in {fixed, roll,
slide}, NNLS warm starts uniform in [0, 2] N (partly below the floor), a fixed seed.

Tolerance: ``rtol = 1e-9`` plus ``atol = 1e-12`` in each term's unit. The absolute part
is needed because a reachable fingertip's reach error is pure rounding (~1e-16 m per
arm and state), which two implementations cannot reproduce relatively; everything else
agrees to ~1e-13 relative.

Mutation tests check that the comparison is not vacuous: the NumPy reference with a
flipped slip sign or a wrong rolling turn disagrees with the kernel.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import reconfig  # noqa: F401  (enables float64)
from benchmarks import numpy_energy, python_energy
from kernels.energy_weights import default_weights
from kernels.planar.chain import energy as chain_energy
from reconfig.config.loading import load_scene
from reconfig.planar import model as geometry
from reconfig.planar.placement import initial_state
from tests.paths import ROOT

EXAMPLES = ROOT / "examples"
SCENES = (
    "three-arms-ellipse",
    "three-arms-ellipse-obstacle",
    "disc-vertical",
    "rounded-polygon",
)
STEPS = 8
CHAINS = 16
OPTIONS = dict(force_iterations=10, clearance_iterations=12, substeps=2)
RTOL, ATOL = 1e-9, 1e-12

# The kernel warm-starts either every state from its own weights (lam (K+1, 2n, C) in and
# out) or the first state from lam_start (2n, C) and each later one from the state before.
PER_STATE = "lam" in chain_energy.ChainTerms._fields
LAM_FIELD = "lam" if PER_STATE else "lam_start"

_problem = jax.jit(chain_energy.chain_problem, static_argnames="steps")  # eager: 8 s
_chain = jax.jit(functools.partial(chain_energy.chain_energy, **OPTIONS))
# LLVM's backend optimisation off: compiles ~40% faster; XLA's own (HLO) passes still run,
# and rounding differences from code generation are far below the tolerance.
COMPILER_OPTIONS = {"xla_backend_optimization_level": 0}


@functools.cache
def case(name: str):
    """Problem, candidates and the kernel's terms for one scene (compiled once each)."""
    scene = load_scene(EXAMPLES / f"{name}.toml")
    start = np.asarray(scene.object.start)
    segment = geometry.segment(scene, start, start + np.array([0.01, 0.0, 0.1]))
    model = geometry.force_model(scene, lever=0.05)
    contacts, q0 = initial_state(scene)
    problem = _problem(segment, model, contacts, q0, steps=STEPS)
    # With a violation step, so the references check it too (random candidates break
    # some hard rules and keep others).
    weights = default_weights(jnp.float64)._replace(violation=jnp.asarray(10.0))
    n = len(scene.agents)

    rng = np.random.default_rng(20240611)
    std = np.concatenate([rng.uniform(0.003, 0.005, CHAINS - 4), np.full(4, 0.04)])
    X = rng.normal(0.0, 1.0, (CHAINS, n, STEPS)) * std[:, None, None]
    modes = rng.integers(0, 3, (CHAINS, n, STEPS)).astype(np.int32)
    lam_shape = (CHAINS, STEPS + 1, 2 * n) if PER_STATE else (CHAINS, 2 * n)
    lam = rng.uniform(0.0, 2.0, lam_shape)

    arguments = (
        problem,
        weights,
        jnp.asarray(X.transpose(2, 1, 0)),
        jnp.asarray(modes.transpose(2, 1, 0)),
        jnp.asarray(np.moveaxis(lam, 0, -1)),
    )
    terms = _chain.lower(*arguments).compile(compiler_options=COMPILER_OPTIONS)(*arguments)
    kernel = {f: np.asarray(v) for f, v in terms._asdict().items()}
    kernel[LAM_FIELD] = np.moveaxis(kernel[LAM_FIELD], -1, 0)  # chains first
    problem_np, weights_np = numpy_energy.from_jax(problem, weights)
    return dict(
        problem=problem,
        weights=weights,
        problem_np=problem_np,
        weights_np=weights_np,
        X=X,
        modes=modes,
        lam=lam,
        kernel=kernel,
    )


def numpy_terms(c):
    return numpy_energy.energy_terms(
        c["problem_np"], c["weights_np"], c["X"], c["modes"], c["lam"], **OPTIONS
    )


def assert_terms_close(actual: dict, expected: dict, names, where=""):
    for name in names:
        np.testing.assert_allclose(
            actual[name], expected[name], rtol=RTOL, atol=ATOL, err_msg=f"{where}{name}"
        )


def test_candidate_layout_matches_kernel_layout():
    # (C, n, K) for the references is (K, n, C) for the kernel: chain 0's X is X[0].
    c = case("three-arms-ellipse")
    moved = c["X"].transpose(2, 1, 0)
    assert moved.shape == (STEPS, c["X"].shape[1], CHAINS)
    np.testing.assert_array_equal(moved[:, :, 3], c["X"][3].T)


@pytest.mark.parametrize("name", SCENES)
def test_numpy_reference_matches_chain_energy(name):
    c = case(name)
    ref = numpy_terms(c)
    assert_terms_close(ref, c["kernel"], chain_energy.ChainTerms._fields, f"{name}: ")


def test_every_term_is_exercised():
    # Across the cases above, every energy term is far from zero for some chain, so the
    # agreement of each is a real check.
    largest = {}
    for c in [case(name) for name in SCENES]:
        for name in numpy_energy.TERM_NAMES:
            largest[name] = max(largest.get(name, 0.0), float(np.max(c["kernel"][name])))
    assert all(value > 1e-4 for value in largest.values()), largest


@pytest.mark.parametrize(
    "name, count",
    [
        ("three-arms-ellipse", 3),
        ("three-arms-ellipse-obstacle", 1),
        ("disc-vertical", 1),
        ("rounded-polygon", 1),
    ],
)
def test_python_reference_matches(name, count):
    c = case(name)
    ref = numpy_terms(c)
    problem_py, weights_py = python_energy.from_jax(c["problem"], c["weights"])
    # The first candidates and one of the wide ones.
    for chain in list(range(count - 1)) + [CHAINS - 1]:
        terms = python_energy.energy_terms(
            problem_py,
            weights_py,
            c["X"][chain].tolist(),
            c["modes"][chain].tolist(),
            c["lam"][chain].tolist(),
            **OPTIONS,
        )
        for name_ in numpy_energy.TERM_NAMES:
            for other, label in ((ref, "numpy"), (c["kernel"], "kernel")):
                np.testing.assert_allclose(
                    terms[name_],
                    other[name_][chain],
                    rtol=RTOL,
                    atol=ATOL,
                    err_msg=f"{name} chain {chain} {name_} vs {label}",
                )
        lam = np.asarray(terms["lam"])
        np.testing.assert_allclose(lam, ref["lam"][chain], rtol=RTOL, atol=ATOL)
        assert (
            python_energy.energy(
                problem_py,
                weights_py,
                c["X"][chain].tolist(),
                c["modes"][chain].tolist(),
                c["lam"][chain].tolist(),
                **OPTIONS,
            )
            == terms["energy"]
        )


def _disagrees(ref: dict, kernel: dict, names) -> list[str]:
    return [
        n for n in names if not np.allclose(ref[n], kernel[n], rtol=100 * RTOL, atol=100 * ATOL)
    ]


def test_flipped_slip_sign_is_detected(monkeypatch):
    c = case("three-arms-ellipse")
    monkeypatch.setattr(numpy_energy, "slip_signs", lambda X: -np.sign(X))
    wrong = _disagrees(numpy_terms(c), c["kernel"], ("energy", "force", "quality"))
    assert wrong == ["energy", "force", "quality"]


def test_wrong_rolling_turn_is_detected(monkeypatch):
    c = case("three-arms-ellipse")
    monkeypatch.setattr(numpy_energy, "rolling_turn", lambda ds, r, turned: ds / r - turned)
    wrong = _disagrees(numpy_terms(c), c["kernel"], chain_energy.ChainTerms._fields)
    assert "energy" in wrong and "joint_limits" in wrong, wrong


def test_measure_rates_run():
    c = case("three-arms-ellipse")
    assert numpy_energy.measure_rate(c["problem"], c["weights"], 8, repeats=1) > 0
    assert python_energy.measure_rate(c["problem"], c["weights"], 2, repeats=1) > 0
