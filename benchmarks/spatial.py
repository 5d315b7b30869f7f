"""The spatial kernel's throughput and the spatial examples' whole plans.

- ``spatial.kernel.<C>.step_evals_per_s``: contact-step evaluations per second of the
  spatial planner's annealing block (``SpatialLocalPlanner.block``: ``BLOCK`` Metropolis
  iterations of ``C`` chains, each iteration the batch evaluator, then the Metropolis
  tests with the next proposals, as two compiled calls; each candidate a rollout of ``K`` steps of
  three arms: Montana RK4, re-projection, damped-least-squares IK, distances, pyramid
  NNLS), float64, on the sphere example's first segment. Compile time (ahead of time,
  all the block's executables) is reported apart as ``spatial.kernel.<C>.compile_s``;
  the rate is ``C * BLOCK * K`` over the median of warm calls, on one device. With
  several devices (``python -m benchmarks`` makes one per core) the same block with the
  chains split over all of them, as the planner runs it, is
  ``spatial.kernel.<C>.step_evals_per_s.sharded``. ``spatial.kernel.hand.<C>.*``:
  the same block on ``hand-sphere`` (a Panda carrying a three-fingered hand: three
  fingertips sharing a 19-joint tree).
- ``plan.<scene>.wall_s`` and ``warm_s`` of the spatial examples, as ``benchmarks.plan``
  measures the planar ones (a fresh process without a disk cache, then a second plan in
  the same process).

``python -m benchmarks.spatial`` prints the rows.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
SCENES = ("spatial-sphere", "spatial-ellipsoid", "spatial-cylinder")
CHAINS = (32, 128, 512)
BLOCK = 20
STEPS = 8


HAND_CHAINS = (32, 128)


def kernel_rows(
    chain_counts=CHAINS,
    repeats: int = 3,
    scene_name: str = "spatial-sphere",
    prefix: str = "",
    baseline: bool = False,
) -> list[tuple]:
    """The kernel rows (module docstring); ``baseline``: also the same block with the
    readable body distances (``kernels.spatial.energy.body_distances`` vmapped) in place
    of the chain-minor ones, one device, and the ratio of the two in this run."""
    import jax

    from reconfig.config.loading import load_scene

    scene = load_scene(EXAMPLES / f"{scene_name}.toml")
    one_device, devices = jax.devices()[:1], jax.devices()
    rows = []
    for C in chain_counts:
        notes = f"{C} chains x {BLOCK} iterations x {STEPS} steps, {scene_name}, float64"
        rate, compile_s = _block_rate(scene, C, one_device, repeats)
        rows += [
            (f"spatial.kernel.{prefix}{C}.step_evals_per_s", rate, "1/s", notes + ", one device"),
            (f"spatial.kernel.{prefix}{C}.compile_s", compile_s, "s", "ahead-of-time compile"),
        ]
        if baseline:
            base_rate, base_compile_s = _block_rate(scene, C, one_device, repeats, readable=True)
            name = f"spatial.kernel.{prefix}{C}.readable_distances"
            rows += [
                (f"{name}.step_evals_per_s", base_rate, "1/s",
                 notes + ", one device, the readable body distances (vmap of body_distances)"),
                (f"{name}.compile_s", base_compile_s, "s", "ahead-of-time compile"),
                (f"spatial.kernel.{prefix}{C}.vs_readable_distances", rate / base_rate, "x",
                 "chain-minor body distances over the readable ones, same block, same run"),
            ]  # fmt: skip
        if len(devices) > 1 and C % len(devices) == 0:  # split, as the planner runs them
            rate, compile_s = _block_rate(scene, C, devices, repeats)
            name = f"spatial.kernel.{prefix}{C}"
            rows += [
                (
                    f"{name}.step_evals_per_s.sharded",
                    rate,
                    "1/s",
                    f"{notes}, {len(devices)} devices",
                ),
                (f"{name}.compile_s.sharded", compile_s, "s", "ahead-of-time compile"),
            ]
    return rows


def _block_rate(scene, C: int, devices, repeats: int, readable=False) -> tuple[float, float]:
    """(contact steps per second, compile seconds) of the spatial planner's annealing
    block of ``C`` chains on ``devices`` (``readable``: with the readable body
    distances), on the scene's first 2 cm: the median of ``repeats`` warm calls."""
    import dataclasses
    import functools

    import jax
    import jax.numpy as jnp

    from kernels import annealer
    from kernels.modes import FIXED, ROLL
    from reconfig.spatial.local_planner import SpatialLocalPlanner, SpatialState
    from reconfig.spatial.robot_model import scene_robots

    state = SpatialState.initial(scene)
    target = np.asarray(scene.object.start, float)
    target[0] += 0.02
    n = len(scene.agents)
    settings = dataclasses.replace(scene.annealer, chains=C, steps_per_segment=STEPS)
    rng = np.random.default_rng(0)
    X = jnp.asarray(rng.normal(0.0, 1e-3, (C, n, STEPS, 2)))
    # As the planner's chains start: fixed, a hand's fingertips rolling.
    spin_free = np.array(scene_robots(scene).kernel.layout.spin_free, bool)[None, :, None]
    modes = jnp.asarray(np.broadcast_to(np.where(spin_free, ROLL, FIXED), (C, n, STEPS)), jnp.int32)
    energy = jnp.ones(C)
    lam = jnp.zeros((C, STEPS + 1, 4 * n))
    chains = annealer.Chain(X, modes, energy, lam, X, modes, energy, jnp.zeros(C, jnp.int32))
    keys = jax.random.split(jax.random.PRNGKey(0), C)
    temperatures = jnp.full((C, BLOCK), 1e-2)  # per chain
    scales = jnp.full(BLOCK, 1e-3)
    planner = SpatialLocalPlanner(scene, settings, devices=devices)
    run = planner.run_for(state, target, readable_distances=readable)
    block = functools.partial(planner.block, run, chains, keys, temperatures, scales)
    seconds = _median_seconds(block, repeats)
    return C * BLOCK * STEPS / seconds, run.timings["compile_s"]


def _median_seconds(block, repeats: int) -> float:
    """Median wall seconds of warm calls of ``block()`` (after one untimed call, which
    compiles)."""
    import jax

    jax.block_until_ready(block())
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(block())
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def measure(scenes=SCENES, repeats: int = 1) -> list[tuple]:
    from benchmarks import plan

    rows = kernel_rows(baseline=True)
    rows += kernel_rows(HAND_CHAINS, scene_name="hand-sphere", prefix="hand.")
    rows += [r for r in plan.measure(scenes, repeats=repeats, cached=()) if r[0] != "plan.import_s"]
    return rows


if __name__ == "__main__":
    for row in measure(sys.argv[1:] or SCENES):
        print(row)
