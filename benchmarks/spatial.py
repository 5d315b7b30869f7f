"""The spatial kernel's throughput and the spatial examples' whole plans.

- ``spatial.kernel.<C>.step_evals_per_s``: contact-step evaluations per second of the
  spatial annealing block (``reconfig.spatial.local_planner.anneal_block``: ``BLOCK``
  Metropolis iterations of ``C`` chains, each a rollout of ``K`` steps of three arms:
  Montana RK4, re-projection, damped-least-squares IK, distances, pyramid NNLS), float64,
  on the sphere example's first segment. Compile time (ahead of time) is reported apart
  as ``spatial.kernel.<C>.compile_s``; the rate is ``C * BLOCK * K`` over the median of
  warm calls, on one device. With several devices (``python -m benchmarks`` makes one
  per core) the same block with the chains split over all of them, as the planner runs
  it, is ``spatial.kernel.<C>.step_evals_per_s.sharded``. ``spatial.kernel.hand.<C>.*``:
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
    import functools

    import jax
    import jax.numpy as jnp

    from kernels import annealer
    from kernels.modes import FIXED, ROLL
    from reconfig.annealing import EXECUTABLES
    from reconfig.chain_devices import ChainDevices
    from reconfig.config.loading import load_scene
    from reconfig.spatial import model as sg
    from reconfig.spatial.local_planner import (
        CHAIN_ARGUMENTS,
        SpatialLocalPlanner,
        SpatialState,
        anneal_block,
    )

    scene = load_scene(EXAMPLES / f"{scene_name}.toml")
    state = SpatialState.initial(scene)
    planner = SpatialLocalPlanner(scene)
    target = np.asarray(scene.object.start, float)
    target[0] += 0.02
    segment = sg.segment(scene, sg.segment_poses(state.pose, target, STEPS))
    contacts = jax.tree_util.tree_map(jnp.asarray, state.contacts)
    q = jnp.asarray(state.q)
    n = len(scene.agents)
    rows = []
    for C in chain_counts:
        rng = np.random.default_rng(0)
        X = jnp.asarray(rng.normal(0.0, 1e-3, (C, n, STEPS, 2)))
        # As the planner's chains start: fixed, a hand's fingertips rolling.
        spin_free = np.array(segment.robots.layout.spin_free, bool)[None, :, None]
        modes = jnp.asarray(
            np.broadcast_to(np.where(spin_free, ROLL, FIXED), (C, n, STEPS)), jnp.int32
        )
        energy = jnp.ones(C)
        lam = jnp.zeros((C, STEPS + 1, 4 * n))
        chains = annealer.Chain(X, modes, energy, lam, X, modes, energy, jnp.zeros(C, jnp.int32))
        keys = jax.random.split(jax.random.PRNGKey(0), C)
        temperatures = jnp.full((C, BLOCK), 1e-2)  # per chain
        scales = jnp.full(BLOCK, 1e-3)
        args = [segment, contacts, q, planner.weights, chains, keys, temperatures, scales]
        args += [jnp.float64(0.05), jnp.int32(2)]  # flip probability, min holding
        notes = f"{C} chains x {BLOCK} iterations x {STEPS} steps, {scene_name}, float64"
        compiled, compile_s = EXECUTABLES.get(f"bench{C}", anneal_block, None, *args)
        rate = C * BLOCK * STEPS / _median_seconds(compiled, args, repeats)
        rows += [
            (f"spatial.kernel.{prefix}{C}.step_evals_per_s", rate, "1/s", notes + ", one device"),
            (f"spatial.kernel.{prefix}{C}.compile_s", compile_s, "s", "ahead-of-time compile"),
        ]
        if baseline:
            readable_block = functools.partial(anneal_block, distances=None)
            compiled, base_compile_s = EXECUTABLES.get(
                f"bench{C}.readable", readable_block, None, *args
            )
            base_rate = C * BLOCK * STEPS / _median_seconds(compiled, args, repeats)
            name = f"spatial.kernel.{prefix}{C}.readable_distances"
            rows += [
                (f"{name}.step_evals_per_s", base_rate, "1/s",
                 notes + ", one device, the readable body distances (vmap of body_distances)"),
                (f"{name}.compile_s", base_compile_s, "s", "ahead-of-time compile"),
                (f"spatial.kernel.{prefix}{C}.vs_readable_distances", rate / base_rate, "x",
                 "chain-minor body distances over the readable ones, same block, same run"),
            ]  # fmt: skip
        devices = ChainDevices(C, chain_axis=0)
        if devices.count > 1:  # the chains split over every device, as the planner runs them
            placed = [
                devices.by_chain(a) if i in CHAIN_ARGUMENTS else devices.replicated(a)
                for i, a in enumerate(args)
            ]
            compiled, compile_s = EXECUTABLES.get(f"bench{C}.sharded", anneal_block, None, *placed)
            rate = C * BLOCK * STEPS / _median_seconds(compiled, placed, repeats)
            name = f"spatial.kernel.{prefix}{C}"
            rows += [
                (
                    f"{name}.step_evals_per_s.sharded",
                    rate,
                    "1/s",
                    f"{notes}, {devices.count} devices",
                ),
                (f"{name}.compile_s.sharded", compile_s, "s", "ahead-of-time compile"),
            ]
    return rows


def _median_seconds(compiled, args, repeats: int) -> float:
    """Median wall seconds of warm calls (after one untimed call)."""
    import jax

    jax.block_until_ready(compiled(*args))
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(compiled(*args))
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
