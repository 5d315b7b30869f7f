"""The spatial local planner: how every arm rolls or slides between two spatial subgoals.

The planar planner's method (MODEL.md §6-7) on the spatial kernels: ``chains``
candidate relative velocity matrices ``X`` (n, K, 2) with modes (n, K) are annealed at
once by ``kernels.annealer`` (Metropolis, geometric cooling from a ``T_0`` that accepts
``reconfig.annealing.INITIAL_ACCEPTANCE`` of the first uphill moves; ``method =
"greedy"`` runs at ``T = 0``, ``"random"`` is the best of ``chains x iterations`` random
draws), scored by ``kernels.spatial.energy`` (4-face pyramid force check). The schedule,
block loop and early stop are the shared driver's (``reconfig.annealing``). The best
candidate is rolled out again and judged step by step, and its contact forces are
refined in the EXACT friction cone on the host (``reconfig.spatial.forces``). A result
always says what it reached and, when no admissible motion was found, why.

Compilation: the segment, start state and schedule are traced arguments of one batch
evaluator per scene shape (:func:`_evaluate_batch`: the start, the calibration, every
annealing iteration, random selection and the judgement), so new segments and seeds
reuse it (kept for the process in ``reconfig.annealing.EXECUTABLES``); the iterations
are driven from the host with small compiled proposal and Metropolis steps. The chains
are split over every device (``reconfig.chain_devices``: one per core from the command
line). Float64 throughout.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from kernels import annealer
from kernels.modes import FIXED, ROLL, SLIDE, keep_holding
from kernels.spatial import contact as spatial_contact
from kernels.spatial import energy as spatial_energy
from kernels.spatial import robots as kr
from kernels.spatial import rollout as spatial_rollout
from kernels.spatial.chain import distances as chain_distances
from reconfig import annealing
from reconfig.annealing import EXECUTABLES, INITIAL_ACCEPTANCE, AnnealingResult
from reconfig.chain_devices import ChainDevices
from reconfig.config import scene as sc
from reconfig.config.settings import AnnealerSettings
from reconfig.errors import ReconfigError
from reconfig.holding_contacts import holding_violation
from reconfig.spatial import model as sg
from reconfig.spatial.forces import refine_spatial_segment
from reconfig.spatial.placement import initial_state
from reconfig.spatial.robot_model import scene_robots
from reconfig.spatial.swept_collisions import step_distances, swept_violation

REACH_TOLERANCE = 1e-4  # m of fingertip miss (position plus tip radius times rotation)
PENETRATION_TOLERANCE = 1e-6  # m
FORCE_TOLERANCE = 1e-3  # N of pyramid residual per step before the exact refinement
START_SCALE = 0.2  # start chains' X spread, in units of the proposal scale
ROTATION_SCALE = 8.0  # rolling entries are rad: proposal_scale (m) / tip radius ~ 8 x
# Early stop: a stalled best energy below this (no hard residual left) stands for an
# admissible best candidate.
ADMISSIBLE_ENERGY = 1.0


@dataclass(frozen=True)
class SpatialState:
    """Where a segment starts: the object pose (7,), world; the contact states (fields
    with a leading agent axis, NumPy); the robots' joint vector (J,), rad (m on prismatic
    joints; ``reconfig.spatial.robot_model``). ``initial(scene)`` is
    the scene's start, agents placed at their contacts (``placement``)."""

    pose: np.ndarray
    contacts: spatial_contact.ContactState
    q: np.ndarray

    @staticmethod
    def initial(scene: sc.Scene) -> SpatialState:
        contacts, q = initial_state(scene)
        return SpatialState(
            np.asarray(scene.object.start, np.float64),
            jax.tree_util.tree_map(np.asarray, contacts),
            np.asarray(q),
        )


@dataclass(frozen=True, kw_only=True)
class SpatialPlanResult(AnnealingResult):
    """The best motion found for one spatial segment: ``X`` (n, K, 2) per step, the
    rolling turn (rad) or sliding displacement (m), in ``C_f``; ``timings`` compile_s,
    anneal_s, judge_s, refine_s, total_s."""

    poses: np.ndarray
    """(K+1, 7) object poses."""
    rollout: spatial_rollout.SpatialRollout
    """NumPy states at every step."""
    forces: np.ndarray | None
    """(K+1, n, 3) refined forces in the object contact frames, N (None if not refined)."""
    end_state: SpatialState


@dataclass(frozen=True)
class _Run:
    """One :meth:`SpatialLocalPlanner.plan` call: the segment (jax arrays), its start
    contacts and joint angles, the random key, the mode-flip probability, the holding
    contacts every step keeps (``planner.min_holding_contacts``), the batch evaluation
    (compiled) and the timings it fills."""

    segment: object
    contacts: spatial_contact.ContactState
    q: jax.Array
    key: jax.Array
    flip: jax.Array
    min_holding: jax.Array
    evaluate: object
    timings: dict


CHAIN_ARGUMENTS = (4, 5, 6)
"""Positions of :func:`_evaluate_batch`'s per-chain arguments (X, modes, lam): split over
the devices."""


def _evaluate_batch(
    segment, contacts, q, weights, X, modes, lam, *, distances=chain_distances.rollout_distances
):
    """Energy terms and rollouts of a batch of candidates ``X`` (C, n, K, 2). The one large
    executable: behind the chains' start, the temperature calibration, every annealing
    iteration (:func:`reconfig.annealing.stepped_block`), random selection and the
    judgement (a batch of copies of the best). ``distances``: the body distances'
    kernel (the chain-minor one; None: the readable ``body_distances``, the benchmarks'
    baseline)."""

    def one(x, m, l):
        return spatial_energy.candidate_energy(
            segment, contacts, q, x, m, l, weights, distances=distances
        )

    return jax.vmap(one)(X, modes, lam)


def _iteration_keys(keys, iterations):
    """Every chain's (propose keys, accept keys) for ``iterations`` iterations from its
    block key ``keys`` (C, 2): each (C, iterations, 2) (``kernels.annealer.iteration_keys``)."""
    return jax.vmap(lambda k: annealer.iteration_keys(k, iterations))(keys)


def _proposals(X, modes, keys, scale, flip, min_holding):
    """One proposal from each chain's candidate ``X`` (C, n, K, 2), ``modes`` (C, n, K)
    with its key (C, 2) (``kernels.annealer.propose``, blocks of 2 steps)."""
    return jax.vmap(lambda k, x, m: annealer.propose(k, x, m, scale, flip, 2, min_holding))(
        keys, X, modes
    )


def _advance(chains, X, modes, energy, lam, accept_keys, temperatures, keys, scale, flip, hold):
    """Every chain's Metropolis test of its proposal (``kernels.annealer.metropolis``) at
    its temperature (C,), then its next proposal from where the test leaves it
    (:func:`_proposals` with ``keys``): (chains, energies (C,), X, modes)."""
    chains, e = jax.vmap(annealer.metropolis)(
        chains, X, modes, energy, lam, accept_keys, temperatures
    )
    X_next, modes_next = _proposals(chains.X, chains.modes, keys, scale, flip, hold)
    return chains, e, X_next, modes_next


def _band_excess(segment, contacts):
    """Per step (S): the contacts' band excess (S, n), m."""
    return jax.vmap(lambda c: spatial_energy.contact_band_excess(segment, c))(contacts)


class SpatialLocalPlanner:
    """Annealing local planner of a spatial scene (see the module docstring)."""

    def __init__(self, scene: sc.Scene, settings: AnnealerSettings | None = None, devices=None):
        """``devices``: the JAX devices the chains are split over (default every one)."""
        self.scene = scene
        self.settings = settings if settings is not None else scene.annealer
        self.n = len(scene.agents)
        self._timings = {"compile_s": 0.0}  # replaced per plan() call
        self._devices = ChainDevices(self.settings.chains, chain_axis=0, devices=devices)
        self._copies: dict = {}  # id -> (argument, its copy on every device)
        self.weights = spatial_energy.default_weights(
            min_normal_force=scene.forces.min_normal_force,
            lever=sg.bounding_radius(scene.object.shape),
        )._replace(violation=jnp.float64(self.settings.violation_weight))

    def plan(
        self,
        state: SpatialState,
        target,
        *,
        on_block=None,
        baselines: bool = False,
        min_holding: int | None = None,
    ) -> SpatialPlanResult:
        """The best motion from ``state`` to object pose ``target`` (7,). Annealing may
        stop early (settings ``stop_energy``, ``patience_blocks``); ``on_block(block,
        blocks, best_energy)`` reports progress after each block. ``baselines`` are
        planar only (``method = "greedy"`` or ``"random"`` runs one here).
        ``min_holding``: contacts that must hold in every step, proposed and judged
        (default the scene's ``planner.min_holding_contacts``)."""
        if baselines:
            raise ReconfigError(
                "baselines are planar only; for a spatial scene set annealer.method = "
                '"greedy" or "random" instead'
            )
        t_total = time.perf_counter()
        s = self.settings
        iterations = annealing.block_count(s) * s.block_iterations
        run = self.run_for(state, target, min_holding)
        timings = run.timings
        X0, modes0 = self._start_candidates()
        t0 = time.perf_counter()
        chains = self._start(run, X0, modes0)
        temperatures = np.zeros(iterations)
        adaptation = annealing.ProposalAdaptation.for_settings(s)
        if s.method == "random":
            chains, trace_list = self._random(run, chains, iterations)
        else:
            temperatures, scales = self._schedule(run, chains, iterations)
            chains, trace_list = self._anneal(
                run, chains, temperatures, scales, on_block, adaptation
            )
        timings["anneal_s"] = time.perf_counter() - t0
        traces = np.concatenate(trace_list, axis=0)
        best = int(jnp.argmin(chains.best_energy))
        X = np.asarray(chains.best_X[best])
        # Rolling or sliding without moving is no relative motion: call it fixed (not on a
        # hand's fingertips, whose rolling the inverse kinematics solves from X).
        spin_free = np.array(run.segment.robots.layout.spin_free, bool)
        still = np.all(X == 0.0, axis=-1) & ~spin_free[:, None]
        modes = np.where(still, FIXED, np.asarray(chains.best_modes[best]))
        judged = self._judged(run, X, modes, traces, t_total)
        blocks_run = 0 if s.method == "random" else len(trace_list)
        factors = adaptation.factors if adaptation else [1.0] * blocks_run
        return dataclasses.replace(
            judged,
            temperatures=temperatures[: traces.shape[0]],
            proposal_factors=np.asarray(factors, np.float64),
        )

    def run_for(
        self,
        state: SpatialState,
        target,
        min_holding: int | None = None,
        readable_distances: bool = False,
    ) -> _Run:
        """The segment from ``state`` to ``target`` (7,) with what its annealing needs
        (:class:`_Run`; fresh timings, which become the planner's). ``readable_distances``:
        the batch evaluator with the readable body distances (``body_distances``
        vmapped) in place of the chain-minor ones (the benchmarks' baseline)."""
        s = self.settings
        timings = {"anneal_s": 0.0, "judge_s": 0.0, "refine_s": 0.0, "compile_s": 0.0}
        self._timings = timings
        self._copies = {}  # the last run's copies go
        segment = sg.segment(self.scene, sg.segment_poses(state.pose, target, s.steps_per_segment))
        function, name = _evaluate_batch, "_evaluate_batch"
        if readable_distances:
            function = functools.partial(_evaluate_batch, distances=None)
            name = "_evaluate_batch.readable_distances"
        return _Run(
            segment,
            jax.tree_util.tree_map(jnp.asarray, state.contacts),
            jnp.asarray(state.q),
            jax.random.PRNGKey(s.seed),
            jnp.float64(s.mode_flip_probability),
            jnp.int32(
                self.scene.planner.min_holding_contacts if min_holding is None else min_holding
            ),
            self._on_devices(EXECUTABLES.caller(function, timings, name=name), CHAIN_ARGUMENTS),
            timings,
        )

    def block(self, run: _Run, chains, keys, temperatures, scales):
        """One block of Metropolis iterations of every chain from its block key ``keys``
        (C, 2) at its temperatures (C, B) and proposal ``scales`` (B,): (chains, trace (C,
        B)). Each iteration is two compiled calls (:func:`reconfig.annealing.stepped_block`):
        the batch evaluator, then the Metropolis tests with the next proposals."""
        B = temperatures.shape[1]
        keys_of = self._on_devices(
            EXECUTABLES.caller(
                functools.partial(_iteration_keys, iterations=B),
                run.timings,
                name="_iteration_keys",
                static=B,
            ),
            (0,),
        )
        proposals = self._on_devices(EXECUTABLES.caller(_proposals, run.timings), (0, 1, 2))
        advance = self._on_devices(EXECUTABLES.caller(_advance, run.timings), range(8))

        def propose(chains, keys, scale):
            return proposals(chains.X, chains.modes, keys, scale, run.flip, run.min_holding)

        def evaluate(X, modes, lam):
            terms, _ = run.evaluate(run.segment, run.contacts, run.q, self.weights, X, modes, lam)
            return terms.energy, terms.lam

        def advanced(chains, X, modes, energy, lam, accept_keys, temperatures, keys, scale):
            return advance(
                chains,
                X,
                modes,
                energy,
                lam,
                accept_keys,
                temperatures,
                keys,
                scale,
                run.flip,
                run.min_holding,
            )

        propose_keys, accept_keys = keys_of(keys)
        return annealing.stepped_block(
            chains, propose_keys, accept_keys, temperatures, scales, propose, evaluate, advanced
        )

    def _on_devices(self, call, chain_arguments):
        """``call`` with its arguments at ``chain_arguments`` (positions) split by chain
        over every device and the others copied to each (``reconfig.chain_devices``;
        each argument object copied once, not on every call: the segment carries the
        obstacles' distance grids, and an iteration makes two calls)."""

        def placed(*args):
            return call(
                *(
                    self._devices.by_chain(a) if i in chain_arguments else self._replicated(a)
                    for i, a in enumerate(args)
                )
            )

        return placed

    def _replicated(self, tree):
        """``tree`` copied to every device, once per object and run (:meth:`run_for`
        drops the copies; no-op on one device)."""
        if self._devices.count == 1:
            return tree
        hit = self._copies.get(id(tree))
        if hit is None or hit[0] is not tree:
            hit = (tree, self._devices.replicated(tree))
            self._copies[id(tree)] = hit
        return hit[1]

    def _start_candidates(self) -> tuple[np.ndarray, np.ndarray]:
        """(C, n, K, 2) X and (C, n, K) modes the chains start from: chain 0 still,
        the others Gaussian of ``START_SCALE * proposal_scale`` (seeded); fixed, but a
        hand's fingertips rolling."""
        s = self.settings
        K, n, C = s.steps_per_segment, self.n, s.chains
        rng = np.random.default_rng(s.seed)
        X0 = np.zeros((C, n, K, 2))
        modes0 = np.full((C, n, K), FIXED, np.int32)
        # A hand's fingertips start rolling: their rolling is solved with the joints, so
        # rolling by zero (fixed) is among the motions it can reach.
        modes0[:, np.array(scene_robots(self.scene).kernel.layout.spin_free, bool)] = ROLL
        X0[1:] = rng.normal(0.0, START_SCALE * s.proposal_scale, X0[1:].shape)
        return X0, modes0

    def _start(self, run: _Run, X0, modes0) -> annealer.Chain:
        """The chains at their start candidates, energies evaluated."""
        C, K = X0.shape[0], X0.shape[2]
        lam0 = jnp.zeros((C, K + 1, 4 * self.n))
        terms, _ = run.evaluate(
            run.segment,
            run.contacts,
            run.q,
            self.weights,
            jnp.asarray(X0),
            jnp.asarray(modes0),
            lam0,
        )
        e = terms.energy
        X0, modes0 = jnp.asarray(X0), jnp.asarray(modes0)
        return annealer.Chain(X0, modes0, e, terms.lam, X0, modes0, e, jnp.zeros(C, jnp.int32))

    def _schedule(self, run: _Run, chains, iterations: int) -> tuple[np.ndarray, np.ndarray]:
        """(iterations,) temperatures, geometric from ``T_0`` (0 for greedy descent,
        ``initial_temperature``, or calibrated when that is 0) with the final descent's
        blocks at 0 (``annealer.final_descent``), and proposal scales shrinking with the
        cooling by ``proposal_shrink``."""
        s = self.settings
        if s.method == "greedy":
            T0 = 0.0
        elif s.initial_temperature > 0:
            T0 = s.initial_temperature
        else:
            T0 = self._initial_temperature(run, chains)
        ratio = s.final_temperature_ratio
        temperatures = annealing.geometric_temperatures(T0, ratio, iterations)
        relative = ratio ** annealing.cooling_fractions(iterations)
        scales = annealing.proposal_scales(
            s.proposal_scale, relative, s.proposal_shrink, floor_first=True
        )
        return annealing.with_final_descent(temperatures, s, s.block_iterations), scales

    def _anneal(self, run: _Run, chains, temperatures, scales, on_block, adaptation=None):
        """The schedule block after block (:meth:`block`) until the early stop (a stalled
        best counts as admissible below ``ADMISSIBLE_ENERGY``): (chains, traces per
        block), the proposal scales times ``adaptation``'s factor
        (``annealing.ProposalAdaptation``, None: 1)."""
        s = self.settings
        B, C = s.block_iterations, s.chains
        factors = annealing.cold_factors(C, s.cold_share, s.cold_factor)
        if adaptation is not None:
            adaptation.start(chains)

        def step(chains, b):
            window = slice(b * B, (b + 1) * B)
            factor = 1.0 if adaptation is None else adaptation.factor
            chains, trace = self.block(
                run,
                chains,
                jax.random.split(jax.random.fold_in(run.key, b), C),
                jnp.asarray(factors[:, None] * temperatures[window][None, :]),
                jnp.asarray(scales[window] * factor),
            )
            if adaptation is not None:
                adaptation.ran(chains)
            return chains, np.asarray(trace).T

        def stop(chains, bests):
            admissible = lambda: bests[-1] < ADMISSIBLE_ENERGY  # noqa: E731
            return annealing.should_stop(s, bests, admissible, annealing.stalled_by_difference)

        blocks = len(temperatures) // B
        between = annealing.block_restarts(s, blocks, chain_axis=0)
        return annealing.anneal_blocks(chains, blocks, step, stop, on_block, between)

    def _initial_temperature(self, run: _Run, chains) -> float:
        """``T_0`` accepting :data:`INITIAL_ACCEPTANCE` of an uphill move at the
        ``temperature_quantile`` of the moves proposed from the first chain's start
        (:func:`reconfig.annealing.calibrated_temperature`)."""
        C = chains.X.shape[0]
        keys = jax.random.split(jax.random.fold_in(run.key, 7919), C)
        scale = jnp.float64(self.settings.proposal_scale)
        propose = self._on_devices(EXECUTABLES.caller(_proposals, run.timings), (0, 1, 2))
        X0 = jnp.broadcast_to(chains.X[0], chains.X.shape)
        modes0 = jnp.broadcast_to(chains.modes[0], chains.modes.shape)
        X, modes = propose(X0, modes0, keys, scale, run.flip, run.min_holding)
        lam = jnp.broadcast_to(chains.lam[0], chains.lam.shape)
        terms, _ = run.evaluate(run.segment, run.contacts, run.q, self.weights, X, modes, lam)
        d = np.asarray(terms.energy) - float(chains.energy[0])
        T0 = annealing.calibrated_temperature(d, self.settings.temperature_quantile)
        if T0 is None or T0 <= 0.0:
            return 1e-12 / -math.log(INITIAL_ACCEPTANCE)
        return T0

    def _random(self, run: _Run, chains, iterations: int):
        """Random selection: every chain draws ``iterations`` independent candidates
        (X Gaussian of standard deviation ``proposal_scale``, modes uniform; a step left
        fewer holding contacts than the rule allows rolls everywhere), keeping its best."""
        C = chains.X.shape[0]
        shape = chains.X.shape[1:]
        scale = self.settings.proposal_scale
        draws = jax.random.split(run.key, iterations)
        trace = []
        best_e, best_X, best_m = chains.best_energy, chains.best_X, chains.best_modes
        for it in range(iterations):
            k_x, k_m = jax.random.split(draws[it])
            X = scale * jax.random.normal(k_x, (C, *shape))
            m = jax.random.randint(k_m, (C, *shape[:2]), 0, 3, jnp.int32)
            m = keep_holding(m, jnp.full_like(m, ROLL), run.min_holding, agent_axis=1)
            drawn, _ = run.evaluate(
                run.segment, run.contacts, run.q, self.weights, X, m, chains.lam
            )
            e = jnp.where(jnp.isfinite(drawn.energy), drawn.energy, jnp.inf)
            better = e < best_e
            best_e = jnp.where(better, e, best_e)
            best_X = jnp.where(better[:, None, None, None], X, best_X)
            best_m = jnp.where(better[:, None, None], m, best_m)
            trace.append(np.asarray(e)[None])
        chains = chains._replace(best_energy=best_e, best_X=best_X, best_modes=best_m)
        return chains, trace

    def _judged(self, run: _Run, X, modes, traces, t_total) -> SpatialPlanResult:
        """The candidate ``X``, ``modes`` rolled out, judged and (when admissible so far)
        its forces refined, as the plan's result."""
        t0 = time.perf_counter()
        segment, contacts, q, timings = run.segment, run.contacts, run.q, run.timings
        K, C = X.shape[1], self.settings.chains
        # The batch executable of the chains, on C copies of the best candidate.
        X_b = jnp.broadcast_to(jnp.asarray(X), (C, *X.shape))
        modes_b = jnp.broadcast_to(jnp.asarray(modes), (C, *modes.shape))
        lam = jnp.zeros((C, K + 1, 4 * self.n))
        for _ in range(3):  # converge the NNLS from its own warm start
            terms, rollout = run.evaluate(segment, contacts, q, self.weights, X_b, modes_b, lam)
            lam = terms.lam
        terms = jax.tree_util.tree_map(lambda x: x[0], terms)
        rollout = jax.tree_util.tree_map(lambda x: np.asarray(x[0]), rollout)
        X = rollout.rolling  # the RVM as done (a hand's rolling fingertips: as solved)
        reason = self._geometric_violation(segment, rollout, X, modes)
        if not reason:
            reason = holding_violation(modes, int(run.min_holding))
        if not reason:  # between the steps: links, fingertips and object along the motion
            reason = swept_violation(segment, rollout.q, self.scene, PENETRATION_TOLERANCE)
        timings["judge_s"] = time.perf_counter() - t0
        forces = None
        if not reason:
            t0 = time.perf_counter()
            # The segment's last step keeps its motion's modes (the plan goes on).
            refined = self.refine(
                segment,
                rollout,
                np.concatenate([X, X[:, -1:]], axis=1),
                np.concatenate([modes, modes[:, -1:]], axis=1),
            )
            if not refined.solved:
                reason = f"forces: {refined.reason}"
            else:
                forces = np.asarray(refined.forces)
                # Judged as the plan's final refinement judges it, should the plan end
                # here: the last step at rest, every contact fixed.
                n = X.shape[0]
                rest = self.refine(
                    segment,
                    rollout,
                    np.concatenate([X, np.zeros((n, 1, 2))], axis=1),
                    np.concatenate([modes, np.full((n, 1), FIXED)], axis=1),
                    steps=slice(-1, None),
                )
                if not rest.solved:
                    reason = f"forces at rest at the segment's end: {rest.reason}"
            timings["refine_s"] = time.perf_counter() - t0
        end = SpatialState(
            np.asarray(segment.poses[-1]),
            jax.tree_util.tree_map(lambda x: np.asarray(x[-1]), rollout.contacts),
            np.asarray(rollout.q[-1]),
        )
        timings["total_s"] = time.perf_counter() - t_total
        return SpatialPlanResult(
            status=annealing.status_of(reason),
            reason=reason,
            X=X,
            modes=modes,
            energy=float(terms.energy),
            terms={k: float(v) for k, v in terms._asdict().items() if k != "lam"},
            poses=np.asarray(segment.poses),
            rollout=rollout,
            forces=forces,
            end_state=end,
            traces=traces,
            timings=timings,
        )

    def _geometric_violation(self, segment, rollout, X, modes) -> str:
        """The first violated geometric constraint ("" when none), step by step."""
        names = [a.name for a in self.scene.agents]
        robots = scene_robots(self.scene)
        tip_r = np.array([a.tip_radius for a in self.scene.agents])
        miss = rollout.position_error + tip_r[None] * rollout.orientation_error
        max_step = np.asarray(segment.robots.max_step)
        steps = miss.shape[0]
        contacts = jax.tree_util.tree_map(jnp.asarray, rollout.contacts)
        # Every body pair's distance (K+1, D), by the swept check's executable.
        distances = step_distances(segment, rollout.q)
        band = np.asarray(EXECUTABLES.caller(_band_excess, self._timings)(segment, contacts))
        labels = robots.distance_labels(spatial_energy.object_obstacle_count(segment))
        for k in range(steps):
            for i, name in enumerate(names):
                if miss[k, i] > REACH_TOLERANCE:
                    return (
                        f"step {k}: agent {name!r} cannot reach its fingertip pose (misses by "
                        f"{rollout.position_error[k, i]:.3g} m and "
                        f"{rollout.orientation_error[k, i]:.3g} rad)"
                    )
            if k:
                excess = np.abs(rollout.q[k] - rollout.q[k - 1]) - max_step
                if np.max(excess) > 1e-12:
                    j = int(np.argmax(excess))
                    robot, joint = robots.joint_name(j)
                    limit = "max_prismatic_step" if robots.prismatic[j] else "max_joint_step"
                    return (
                        f"step {k}: {robot} moves joint {joint!r} by "
                        f"{abs(rollout.q[k, j] - rollout.q[k - 1, j]):.3g} in one step "
                        f"(planner.{limit} = {max_step[j]:g})"
                    )
            worst = float(np.min(distances[k]))
            if worst < float(segment.clearance) - PENETRATION_TOLERANCE:
                pair = labels[int(np.argmin(distances[k]))]
                return (
                    f"step {k}: {pair} are {worst:.3g} m apart, below planner.clearance = "
                    f"{float(segment.clearance):g} m"
                )
            if np.any(band[k] > 0):
                i = int(np.argmax(band[k]))
                return (
                    f"step {k}: agent {names[i]!r}'s contact leaves the cylinder's side by "
                    f"{band[k, i]:.3g} m"
                )
        return ""

    def refine(self, segment, rollout, X_at, modes_at, steps: slice = slice(None)):
        """Exact-cone forces at the rolled-out segment's ``steps`` (default every one;
        host QPs) at the largest friction margin up to ``forces.target_margin``; ``X_at``
        (n, S, 2) and ``modes_at`` (n, S) are the motions from each of the S steps. With
        ``forces.torque_limits``, agents' ``max_torque`` bound ``|J^T f|``."""
        modes_at = np.asarray(modes_at, np.int32).T  # one executable for every caller
        X_at = np.swapaxes(np.asarray(X_at, np.float64), 0, 1)
        contacts = jax.tree_util.tree_map(jnp.asarray, rollout.contacts)
        G, slips, torque_maps = (
            np.asarray(x)
            for x in EXECUTABLES.caller(_grasp_terms, self._timings)(
                segment, contacts, jnp.asarray(rollout.q), jnp.asarray(X_at),
                jnp.asarray(modes_at),
            )
        )  # fmt: skip
        G, slips, torque_maps = G[steps], slips[steps], torque_maps[steps]
        f = self.scene.forces
        max_torque = scene_robots(self.scene).max_torque if f.torque_limits else None
        return refine_spatial_segment(
            G,
            np.asarray(segment.w_ext)[steps],
            np.asarray(segment.mu),
            modes_at[steps],
            slips,
            f.min_normal_force,
            f.max_normal_force,
            backend=f.solver,
            torque_maps=torque_maps if max_torque is not None else None,
            max_torque=max_torque,
            target_margin=f.target_margin,
        )


def _grasp_terms(segment, contacts, q, X_at, modes_at):
    """Per step (S): the grasp matrix (6, 3n), the sliding contacts' unit slips (n, 2) and
    the joint-torque maps (n, J, 3) of contact-frame forces, ``tau = sum_i J_c,i^T C_o,i
    f_i`` (:func:`joint_torque_maps` at the outward normals, ``C_o``'s z axes)."""

    def one(contacts_k, T, q_k, X_k, modes_k):
        G, frames = spatial_energy.step_grasp(segment, contacts_k, T)
        slips = spatial_energy.step_slips(contacts_k, X_k, modes_k)
        maps = joint_torque_maps(segment.robots, q_k, frames[..., 2]) @ frames
        return G, slips, maps

    return jax.vmap(one)(contacts, segment.poses, q, X_at, modes_at)


def joint_torque_maps(robots, q, normals):
    """(n, J, 3): the joint torques (N m) per unit world force (N) of each contact on
    the object, ``J_c^T`` of the contact point as a material point of its tip link,
    ``tip_radius`` from the fingertip centre against the outward unit normal ``normals``
    (n, 3), world (``kernels.spatial.robots.contact_jacobians``: a tangential force's
    moment about the centre is included); ``q`` (J,). Joint ``m``'s torque is ``sum_i
    maps[i, m] @ f_i``: fingertips sharing a robot's joints add up. Sign of
    ``kernels.spatial.robots.joint_torques``."""
    return jnp.swapaxes(kr.contact_jacobians(robots, q, normals), 1, 2)


__all__ = ["SLIDE", "SpatialLocalPlanner", "SpatialPlanResult", "SpatialState"]
