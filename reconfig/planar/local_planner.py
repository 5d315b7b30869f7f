"""The local planner: how every agent rolls or slides between two subgoals (MODEL.md §6-7).

From a state (object pose, contacts, joint angles) and a target pose, :class:`LocalPlanner`
anneals ``chains`` relative velocity matrices at once with the chain kernel
(``kernels.planar.chain.annealer``, float32 by default), takes the best chain's candidate, rolls
it out again in float64 with the readable kernels (``planar_rollout``, ``planar_energy``)
to judge admissibility step by step, and refines the contact forces on the host
(``reconfig.planar.forces``). A result always says what it reached and, when no admissible
motion was found, why. The schedule, ``T_0`` calibration, tempering ladder, block loop
and early stop are the shared driver's (``reconfig.annealing``).

Compilation: one executable per scene shape (agents, steps, chains, shape type, obstacle
count, dtype) and block length, compiled ahead of time and kept for the process
(``reconfig.annealing.EXECUTABLES``). Temperatures, proposal scales, weights, poses and
seeds are traced arguments, so a new schedule, segment or seed never recompiles
(``EXECUTABLES.compile_count`` counts compilations).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np

from kernels.energy_weights import EnergyWeights, default_weights
from kernels.lie import se2
from kernels.modes import FIXED, ROLL
from kernels.planar import contact as planar_contact
from kernels.planar import energy as planar_energy
from kernels.planar import rollout as planar_rollout
from kernels.planar.chain import annealer as chain_annealer
from kernels.planar.chain import energy as chain_energy
from reconfig import annealing
from reconfig.annealing import EXECUTABLES, AnnealingResult
from reconfig.chain_devices import ChainDevices
from reconfig.config import scene as sc
from reconfig.config.settings import AnnealerSettings
from reconfig.errors import ReconfigError
from reconfig.forces.qp_backends import backend_names
from reconfig.forces.segment_forces import SegmentForces
from reconfig.holding_contacts import holding_violation
from reconfig.planar import model as geometry
from reconfig.planar.forces import refine_segment_forces, torque_maps_from
from reconfig.planar.placement import initial_state
from reconfig.planar.start_candidates import world_still_rolling
from reconfig.planar.swept_collisions import swept_violation

# Admissibility tolerances of the float64 re-rollout (per step and agent).
REACH_TOLERANCE = 1e-4  # m of fingertip miss
JOINT_LIMIT_TOLERANCE = 1e-6  # rad beyond a limit
PENETRATION_TOLERANCE = 1e-6  # m of overlap between any pair of bodies
# Re-evaluations of the start that converge its NNLS force checks before annealing.
START_REFINEMENTS = 10

_CHAIN_PROBLEM = jax.jit(chain_energy.chain_problem, static_argnames="steps")


@dataclass(frozen=True)
class LocalState:
    """Where a segment starts: object pose (x, y, theta), world; contact parameters
    ``u`` (n,) and fingertip orientations relative to the object ``phi_rel`` (n,), rad;
    joint angles ``q`` (n, L), rad."""

    pose: np.ndarray
    u: np.ndarray
    phi_rel: np.ndarray
    q: np.ndarray

    @staticmethod
    def initial(scene: sc.Scene) -> LocalState:
        """The scene's start: agents placed at their contacts (``placement``)."""
        contacts, q = initial_state(scene)
        u, phi_rel = np.asarray(contacts.u), np.asarray(contacts.phi_rel)
        return LocalState(np.asarray(scene.object.start, np.float64), u, phi_rel, np.asarray(q))


@dataclass(frozen=True)
class BaselineResult:
    """A baseline's best candidate, judged like the annealer's (float64 rollout,
    geometry, refined forces)."""

    status: str
    """"admissible" or "inadmissible"."""
    reason: str
    """"" when admissible; else the first violated constraint."""
    X: np.ndarray
    """(n, K) contact advances per step, m."""
    modes: np.ndarray
    """(n, K) FIXED, ROLL, SLIDE."""
    energy: float
    """Float64 energy of the candidate."""
    kernel_energy: float
    """Its energy as the kernel saw it when the baseline chose it."""

    @property
    def admissible(self) -> bool:
        return self.status == "admissible"


@dataclass(frozen=True)
class Baselines:
    """The same energy searched by the prior art and by greedy descent."""

    random_energies: np.ndarray
    """(iterations * chains,) energies of random selection's draws in draw order
    (``chains`` draws per iteration: the same evaluation budget as the annealer)."""
    greedy_traces: np.ndarray
    """(iterations, chains) energies of greedy descent (``T = 0``) from the same start."""
    random_s: float
    """Seconds of random selection's search (its judgement excluded)."""
    greedy_s: float
    """Seconds of greedy descent's search (its judgement excluded)."""
    random_result: BaselineResult | None = None
    """Random selection's best draw, judged."""
    greedy_result: BaselineResult | None = None
    """Greedy descent's best candidate over all its chains, judged."""


@dataclass(frozen=True, kw_only=True)
class LocalPlanResult(AnnealingResult):
    """The best motion found for one planar segment, and how it was found: ``X`` (n, K)
    contact advances along the object boundary per step, m; ``temperatures`` times each
    chain's ladder rung under parallel tempering; ``timings`` compile_s, anneal_s,
    rollout_s, refine_s, baselines_s, total_s."""

    kernel_energy: float
    """Its energy as the annealing kernel saw it (the kernel's dtype)."""
    rollout: planar_rollout.Rollout
    """Float64 states at every step (NumPy), index 0 the start."""
    forces: SegmentForces | None
    """Refined contact forces per step (None when the geometry is already inadmissible)."""
    end_state: LocalState
    best_chain: int
    acceptance: float
    """Fraction of proposals accepted over all chains."""
    baselines: Baselines | None = None
    nonfinite_chains: int = 0
    """Chains (random selection: draw columns) that met at least one non-finite
    proposal."""
    tempering_rungs: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Parallel tempering's rung factors (8,) at the end, from 1 up (geometric unless
    ``annealer.tempering_ladder`` moves them); empty without tempering."""


@dataclass(frozen=True)
class _Run:
    """One :meth:`LocalPlanner.plan` call: its segment, the chain problem and weights in
    the kernel dtype (replicated), seed, mode-flip probability, the holding contacts every
    step keeps (``planner.min_holding_contacts``), the converged start
    chains, the timings it fills, and when annealing started (and the compile seconds
    spent before, which annealing's time leaves out)."""

    state: LocalState
    target: np.ndarray
    segment: planar_rollout.Segment
    problem: object
    weights: object
    seed: jax.Array
    flip: jax.Array
    min_holding: jax.Array
    start: chain_annealer.ChainState
    timings: dict
    t_anneal: float
    compiled_before: float
    proposal_factors: list = field(default_factory=list)
    """The factor on the proposal scales of each annealing block run."""
    tempering_rungs: list = field(default_factory=list)
    """Parallel tempering's rung factors at the end (empty without)."""


@dataclass
class _Tempering:
    """Parallel tempering's exchange partners (the two alternating (C,) lists, on the host
    and placed on the devices once) and the ladder: each chain's temperature factor,
    fixed or moved by ``adaptation``'s swap rates (``annealer.tempering_ladder``)."""

    partners: list
    device_partners: list
    fixed_rung_of: np.ndarray
    adaptation: annealing.LadderAdaptation | None

    @property
    def rung_of(self) -> np.ndarray:
        """(C,) each chain's temperature factor now."""
        return self.fixed_rung_of if self.adaptation is None else self.adaptation.rung_of


class LocalPlanner:
    """Annealing local planner of a planar scene (see the module docstring)."""

    def __init__(
        self,
        scene: sc.Scene,
        settings: AnnealerSettings | None = None,
        dtype=jnp.float32,
        weights: EnergyWeights | None = None,
        options: chain_annealer.EnergyOptions | None = None,
        lever: float | None = None,
    ):
        bad = [a.name for a in scene.agents if len(a.links) != 3]
        if bad:
            raise ReconfigError(
                f"the annealing kernel needs 3-link arms (closed-form IK); agents {bad} "
                "have other link counts"
            )
        if scene.forces.solver not in backend_names():
            allowed = ", ".join(repr(n) for n in backend_names())
            raise ReconfigError(
                f"forces.solver: unknown QP backend {scene.forces.solver!r}; allowed: {allowed}"
            )
        self.scene = scene
        self.settings = settings if settings is not None else scene.annealer
        self.dtype = jnp.dtype(dtype)
        if self.dtype not in (jnp.float32, jnp.float64):
            raise ReconfigError(f"dtype must be float32 or float64, got {self.dtype}")
        self.weights64 = (
            weights if weights is not None else default_weights(jnp.float64)
        )._replace(
            joint_step=jnp.asarray(scene.planner.max_joint_step, jnp.float64),
            violation=jnp.asarray(self.settings.violation_weight, jnp.float64),
        )
        self.options = options if options is not None else chain_annealer.EnergyOptions()
        self.model = geometry.force_model(scene, lever)
        self.n = len(scene.agents)
        self._devices = ChainDevices(self.settings.chains, chain_axis=-1)

    # ------------------------------------------------------------------ devices

    def _by_chain(self, tree):
        """``tree``'s arrays split along their last (chain) axis over every device."""
        return self._devices.by_chain(tree)

    def _replicated(self, tree):
        """``tree`` copied to every device (no-op on one)."""
        return self._devices.replicated(tree)

    def _ones(self):
        """(C,) ones by chain: every chain's ladder rung without tempering."""
        return self._by_chain(jnp.ones((self.settings.chains,), self.dtype))

    # ------------------------------------------------------------------ annealing

    def plan(
        self,
        state: LocalState,
        target,
        *,
        on_block=None,
        baselines: bool = False,
        min_holding: int | None = None,
    ) -> LocalPlanResult:
        """The best motion from ``state`` to object pose ``target`` (x, y, theta); the
        rotation is taken as given (not wrapped). Annealing may stop early (settings
        ``stop_energy``, ``patience_blocks``); ``on_block(block, blocks, best_energy)``
        reports progress after each block. With ``baselines``, random selection and
        greedy descent search the same energy too (``LocalPlanResult.baselines``).
        ``min_holding``: contacts that must hold in every step, proposed and judged
        (default the scene's ``planner.min_holding_contacts``)."""
        total_start = time.perf_counter()
        target = np.asarray(target, np.float64)
        if target.shape != (3,) or not np.all(np.isfinite(target)):
            raise ReconfigError(f"target pose must be 3 finite numbers (x, y, theta), got {target}")
        s = self.settings
        if s.chains % 2 and s.parallel_tempering:
            raise ReconfigError("parallel tempering needs an even number of chains")
        iterations = annealing.block_count(s) * s.block_iterations
        timings = dict(compile_s=0.0, anneal_s=0.0, rollout_s=0.0, refine_s=0.0, baselines_s=0.0)
        if min_holding is None:
            min_holding = self.scene.planner.min_holding_contacts
        run = self._start(state, target, timings, min_holding)
        if s.method == "random":
            return self._plan_random(run, iterations, total_start)
        temperatures, scales = self._schedule(run, iterations)
        final, traces, judged = self._anneal(run, temperatures, scales, on_block)
        return self._annealed_result(
            run, final, traces, temperatures[: traces.shape[0]], judged, baselines, total_start
        )

    def _problem(self, state: LocalState, target) -> tuple[planar_rollout.Segment, object]:
        segment = geometry.segment(self.scene, state.pose, target)
        contacts = planar_contact.ContactState(jnp.asarray(state.u), jnp.asarray(state.phi_rel))
        problem = _CHAIN_PROBLEM(
            segment, self.model, contacts, jnp.asarray(state.q), self.settings.steps_per_segment
        )
        return segment, problem

    def _start(self, state: LocalState, target, timings: dict, min_holding: int) -> _Run:
        """The segment's chain problem in the kernel dtype and the start chains, their
        force checks converged (each evaluation runs only a few NNLS iterations from the
        last weights: a cold start's residual would make the first moves look downhill
        and spoil the automatic T_0)."""
        s = self.settings
        K, n, C = s.steps_per_segment, self.n, s.chains
        segment, problem64 = self._problem(state, target)
        problem = self._replicated(geometry.cast_floats(problem64, self.dtype))
        weights = self._replicated(geometry.cast_floats(self.weights64, self.dtype))
        X0 = self._by_chain(
            jnp.asarray(self._start_candidates(segment, problem64.poses, state, C), self.dtype)
        )
        modes0 = self._by_chain(jnp.full((K, n, C), ROLL, jnp.int32))
        lam0 = self._by_chain(jnp.zeros((K + 1, 2 * n, C), self.dtype))
        start_args = (problem, weights, X0, modes0, lam0)
        start_fn, compile_s = EXECUTABLES.get(
            "start", _start_function(self.options), self.options, *start_args
        )
        timings["compile_s"] += compile_s
        t_anneal, compiled_before = time.perf_counter(), timings["compile_s"]
        chains = self._by_chain(start_fn(*start_args))
        for _ in range(START_REFINEMENTS):
            chains = self._by_chain(start_fn(problem, weights, X0, modes0, chains.lam))
        seed = jnp.uint32(s.seed)
        flip = jnp.asarray(s.mode_flip_probability, self.dtype)
        return _Run(
            state,
            target,
            segment,
            problem,
            weights,
            seed,
            flip,
            jnp.int32(min_holding),
            chains,
            timings,
            t_anneal,
            compiled_before,
        )

    def _start_candidates(self, segment, poses, state, C: int) -> np.ndarray:
        """(K, n, C) where the chains start: the first half with every contact fixed on
        the object (zero advance), the rest rolling so that every fingertip stays where it
        is in the world (``reconfig.planar.start_candidates``); ``poses`` (K+1, 3) the segment's
        object poses (the chain problem's)."""
        still = world_still_rolling(segment.shape, np.asarray(poses), state.u)  # (n, K)
        K = still.shape[1]
        X0 = np.zeros((K, self.n, C))
        X0[:, :, C // 2 :] = still.T[:, :, None]
        return X0

    def _schedule(self, run: _Run, iterations: int) -> tuple[np.ndarray, np.ndarray]:
        """(iterations,) temperatures and proposal scales: zero and constant for greedy
        descent, else geometric from ``initial_temperature`` (calibrated when 0) with the
        final descent's blocks at 0 (``annealer.final_descent``)."""
        s = self.settings
        if s.method == "greedy":
            return np.zeros(iterations), np.full(iterations, s.proposal_scale)
        T0 = float(s.initial_temperature)
        if T0 <= 0.0:
            T0 = self._calibrate(run)
        temperatures = annealing.geometric_temperatures(T0, s.final_temperature_ratio, iterations)
        scales = annealing.proposal_scales(s.proposal_scale, temperatures / T0, s.proposal_shrink)
        return annealing.with_final_descent(temperatures, s, s.block_iterations), scales

    def _calibrate(self, run: _Run) -> float:
        """``T_0`` accepting ``INITIAL_ACCEPTANCE`` of an uphill move at the
        ``temperature_quantile`` of the first uphill moves: one iteration that accepts
        everything (``T = inf``; the block's executable, its other iterations skipped),
        run from the start and thrown away
        (:func:`reconfig.annealing.calibrated_temperature`)."""
        B = self.settings.block_iterations
        temperatures = np.full(B, np.inf)
        scales = np.full(B, self.settings.proposal_scale)
        seed = jnp.uint32(int(run.seed) ^ 0x5A5A5A5A)
        _, trace = self._block(
            run, run.start, seed, 0, temperatures, self._ones(), scales, active=1
        )
        energy = np.asarray(run.start.energy, np.float64)
        with np.errstate(invalid="ignore"):  # inf - inf: a chain that is never accepted
            dE = np.asarray(trace[0], np.float64) - energy
        T0 = annealing.calibrated_temperature(dE, self.settings.temperature_quantile)
        if T0 is None:
            return max(1e-6, 1e-3 * float(np.min(np.asarray(run.start.energy))))
        return T0

    def _tempering(self):
        """(ladder (C,) each chain's temperature factor, tempering): without parallel
        tempering the ladder is :func:`reconfig.annealing.cold_factors` and tempering is
        None, else a :class:`_Tempering`."""
        s = self.settings
        if not s.parallel_tempering:
            factors = annealing.cold_factors(s.chains, s.cold_share, s.cold_factor)
            return self._by_chain(jnp.asarray(factors, self.dtype)), None
        rungs, rung_of = annealing.tempering_ladder(s.chains, s.final_temperature_ratio)
        adaptation = None
        if s.tempering_ladder == "swap_rates":
            adaptation = annealing.LadderAdaptation(s.chains, s.final_temperature_ratio)
        ladder = self._by_chain(jnp.asarray(rung_of, self.dtype))
        partners = [chain_annealer.exchange_partners(s.chains, rungs, o) for o in (0, 1)]
        placed = [self._replicated(jnp.asarray(p)) for p in partners]
        return ladder, _Tempering(partners, placed, rung_of, adaptation)

    def _anneal(self, run: _Run, temperatures, scales, on_block):
        """(final chains, (iterations, chains) traces, judged): the schedule block after
        block until the early stop; ``judged`` keeps the candidates the stop judged."""
        judged: dict = {}
        ladder, tempering = self._tempering()

        def stop(chains, bests):
            admissible = lambda: self._admissible_best(run, chains, judged)  # noqa: E731
            return annealing.should_stop(self.settings, bests, admissible)

        blocks = len(temperatures) // self.settings.block_iterations
        between = annealing.block_restarts(self.settings, blocks, chain_axis=-1)
        adaptation = annealing.ProposalAdaptation.for_settings(self.settings)
        final, traces = self._run_blocks(
            run,
            run.start,
            run.seed,
            temperatures,
            ladder,
            scales,
            tempering,
            stop,
            on_block,
            between,
            adaptation,
        )
        traces = np.asarray(jax.block_until_ready(traces))
        blocks_run = traces.shape[0] // self.settings.block_iterations
        run.proposal_factors[:] = adaptation.factors if adaptation else [1.0] * blocks_run
        if tempering is not None:
            run.tempering_rungs[:] = tempering.rung_of[: annealing.TEMPERING_RUNGS]
        compiled_while_annealing = run.timings["compile_s"] - run.compiled_before
        run.timings["anneal_s"] = time.perf_counter() - run.t_anneal - compiled_while_annealing
        return final, traces, judged

    def _run_blocks(
        self,
        run: _Run,
        chains,
        seed,
        temperatures,
        ladder,
        scales,
        tempering,
        stop=None,
        on_block=None,
        between=None,
        adaptation=None,
    ):
        """Anneal block after block (``annealing.anneal_blocks``, ``between`` blocks its
        restarts), with replica exchange after each block under ``tempering`` (none after a
        block that ends at ``T = 0``) and the proposal scales times ``adaptation``'s factor
        (``annealing.ProposalAdaptation``, None: 1); (final chains, traces (iterations,
        C))."""
        B = self.settings.block_iterations
        fixed_ladder = ladder
        if adaptation is not None:
            adaptation.start(chains)

        def step(chains, block):
            window = slice(block * B, (block + 1) * B)
            factor = 1.0 if adaptation is None else adaptation.factor
            if tempering is not None and tempering.adaptation is not None:
                ladder = self._by_chain(jnp.asarray(tempering.rung_of, self.dtype))
            else:
                ladder = fixed_ladder
            chains, trace = self._block(
                run, chains, seed, block * B, temperatures[window], ladder, scales[window] * factor
            )
            if adaptation is not None:
                adaptation.ran(chains)
            if tempering is not None and temperatures[window][-1] > 0.0:
                chains = self._exchange(
                    run, chains, seed, block, temperatures[window][-1], tempering
                )
            return chains, trace

        blocks = len(temperatures) // B
        final, traces = annealing.anneal_blocks(chains, blocks, step, stop, on_block, between)
        return final, jnp.concatenate(traces, axis=0)

    def _block(
        self, run: _Run, chains, seed, first: int, temperatures, ladder, scales, active=None
    ):
        """One compiled block of iterations ``first``, ... at ``temperatures`` and
        proposal ``scales``, or only its first ``active`` iterations: (chains, trace (B,
        C))."""
        active = len(temperatures) if active is None else active
        args = (
            run.problem,
            run.weights,
            self._by_chain(chains),
            *self._replicated((seed, jnp.int32(first), jnp.asarray(temperatures, self.dtype))),
            ladder,
            *self._replicated((jnp.asarray(scales, self.dtype), run.flip, run.min_holding)),
            self._replicated(jnp.int32(active)),
        )
        block, compile_s = EXECUTABLES.get(
            "block", _block_function(self.options), self.options, *args
        )
        run.timings["compile_s"] += compile_s
        return block(*args)

    def _exchange(self, run: _Run, chains, seed, block: int, T_last: float, tempering):
        """Replica exchange after ``block`` (partners alternate) at the block's last
        temperature ``T_last`` times each chain's rung; a swap-rate ladder then moves by
        the swaps made."""
        current = jnp.asarray(T_last * tempering.rung_of, self.dtype)
        args = (
            self._by_chain(chains),
            self._by_chain(current),
            tempering.device_partners[block % 2],
            *self._replicated((seed, jnp.int32(block))),
        )
        exchange, compile_s = EXECUTABLES.get(
            "exchange", chain_annealer.replica_exchange_swaps, None, *args
        )
        run.timings["compile_s"] += compile_s
        chains, swapped = exchange(*args)
        if tempering.adaptation is not None:
            tempering.adaptation.exchanged(tempering.partners[block % 2], np.asarray(swapped))
        return chains

    def _admissible_best(self, run: _Run, chains, judged: dict) -> bool:
        """Whether the chains' best candidate is admissible in the float64 judgement
        (kept in ``judged``, so it is not judged twice)."""
        _, X, modes = _best_candidate(chains)
        key = (X.tobytes(), modes.tobytes())
        if key not in judged:
            judged[key] = self._judge(run, X, modes, dict(run.timings))
        return judged[key]["status"] == "admissible"

    def _annealed_result(
        self, run: _Run, final, traces, temperatures, judged, baselines, total_start
    ) -> LocalPlanResult:
        """The best chain's candidate, judged (or taken from the early stop's judgement),
        with the baselines when asked for."""
        timings = run.timings
        best, X, modes = _best_candidate(final)
        key = (X.tobytes(), modes.tobytes())
        result = judged.get(key) or self._judge(run, X, modes, timings)
        iterations = traces.shape[0]
        acceptance = float(np.sum(np.asarray(final.accepted))) / (self.settings.chains * iterations)
        result_baselines = None
        if baselines:
            t0 = time.perf_counter()
            result_baselines = self._baselines(run, iterations)
            timings["baselines_s"] = time.perf_counter() - t0
        timings["total_s"] = time.perf_counter() - total_start
        return LocalPlanResult(
            **result,  # the judgement: status, reason, energy, terms, rollout, forces, end_state
            X=X,
            modes=modes,
            kernel_energy=float(np.asarray(final.best_energy)[best]),
            traces=traces,
            temperatures=temperatures,
            best_chain=best,
            acceptance=acceptance,
            timings=timings,
            baselines=result_baselines,
            nonfinite_proposals=int(np.sum(np.asarray(final.nonfinite))),
            nonfinite_chains=int(np.count_nonzero(np.asarray(final.nonfinite))),
            proposal_factors=np.asarray(run.proposal_factors, np.float64),
            tempering_rungs=np.asarray(run.tempering_rungs, np.float64),
        )

    def _plan_random(self, run: _Run, iterations: int, total_start: float) -> LocalPlanResult:
        """``method = "random"``: the best of ``iterations x chains`` random candidates,
        judged like the annealer's best. Its traces are the draws' energies, (iterations,
        chains), non-finite ones as inf; the schedule is zero."""
        timings = run.timings
        t0 = time.perf_counter()
        compiled_before = timings["compile_s"]
        search = self._random_search(run, iterations)
        timings["anneal_s"] = time.perf_counter() - t0 - (timings["compile_s"] - compiled_before)
        result = self._judge(run, search.X, search.modes, timings)
        timings["total_s"] = time.perf_counter() - total_start
        return LocalPlanResult(
            **result,  # the judgement, as in plan()
            X=search.X,
            modes=search.modes,
            kernel_energy=search.kernel_energy,
            traces=search.energies.reshape(iterations, -1),
            temperatures=np.zeros(iterations),
            best_chain=search.chain,
            acceptance=0.0,
            timings=timings,
            nonfinite_proposals=search.nonfinite,
            nonfinite_chains=search.nonfinite_chains,
        )

    # ------------------------------------------------------------------ judgement

    def _judge(self, run: _Run, X, modes, timings) -> dict:
        """Float64 rollout, energy, admissibility and refined forces of one candidate, as
        the :class:`LocalPlanResult` fields status, reason, energy, terms, rollout,
        forces and end_state."""
        t0 = time.perf_counter()
        segment, state, target = run.segment, run.state, run.target
        contacts = planar_contact.ContactState(jnp.asarray(state.u), jnp.asarray(state.phi_rel))
        rollout, terms = geometry.evaluate(
            _exact_evaluation,
            segment,
            self.model,
            self.weights64,
            contacts,
            jnp.asarray(state.q),
            jnp.asarray(X),
            jnp.asarray(modes),
        )
        timings["rollout_s"] = time.perf_counter() - t0
        names = [a.name for a in self.scene.agents]
        reason = _geometric_violation(
            rollout,
            names,
            self.scene.planner.max_joint_step,
            np.asarray(X, np.float64),
            np.asarray(modes),
            np.asarray(segment.arms.tip_radius, np.float64),
        )
        if not reason:
            reason = holding_violation(modes, int(run.min_holding))
        if not reason:  # between the steps: links, fingertips and object along the motion
            reason = swept_violation(
                segment, rollout.poses, rollout.q, names, PENETRATION_TOLERANCE
            )
        term_values = {k: float(v) for k, v in terms._asdict().items() if k != "weights_lambda"}
        if not reason and not math.isfinite(term_values["energy"]):
            reason = f"the candidate's float64 energy is {term_values['energy']} (not finite)"
        end_state = LocalState(
            np.asarray(target), rollout.contacts.u[-1], rollout.contacts.phi_rel[-1], rollout.q[-1]
        )
        forces = None
        if not reason:
            t0 = time.perf_counter()
            forces = self._refine(segment, rollout, X, modes)
            if not forces.solved:
                reason = f"forces: {forces.reason}"
            else:
                rest = self._refine_at_rest(rollout)
                if not rest.solved:
                    reason = f"forces at rest at the segment's end: {rest.reason}"
            timings["refine_s"] = time.perf_counter() - t0
        return dict(
            status=annealing.status_of(reason),
            reason=reason,
            energy=term_values.pop("energy"),
            terms=term_values,
            rollout=rollout,
            forces=forces,
            end_state=end_state,
        )

    def _refine(self, segment, rollout, X, modes) -> SegmentForces:
        """The segment's forces: each step's wrench from the motion it starts (the last
        keeps the previous motion), each contact's slip sign from its advance."""
        w_ext = np.asarray(planar_energy.external_wrenches(jnp.asarray(rollout.poses), self.model))
        leaving_modes = np.concatenate([modes, modes[:, -1:]], axis=1).T
        slips = np.concatenate([X, X[:, -1:]], axis=1).T
        return self.refine_forces(
            rollout.poses, rollout.contacts.u, rollout.q, leaving_modes, slips, w_ext
        )

    def _refine_at_rest(self, rollout) -> SegmentForces:
        """The forces of the segment's last state as the plan's final refinement judges
        it, should the plan end there: at rest (every contact fixed, gravity alone)."""
        poses = np.asarray(rollout.poses)[-1:]
        w_ext = np.asarray(
            planar_energy.external_wrenches(jnp.asarray(poses), self.model, last_at_rest=True)
        )
        n = self.n
        u, q = np.asarray(rollout.contacts.u)[-1:], np.asarray(rollout.q)[-1:]
        return self.refine_forces(poses, u, q, np.full((1, n), FIXED), np.zeros((1, n)), w_ext)

    def refine_forces(self, poses, u, q, modes, advances, w_ext) -> SegmentForces:
        """Minimum-norm contact forces at N states: object ``poses`` (N, 3), contact
        parameters ``u`` (N, n), joint angles ``q`` (N, n, L), the ``modes`` (N, n) of the
        motion each state starts, the contacts' ``advances`` (N, n) along the boundary in
        that motion (m; their sign is a sliding contact's slip direction) and external
        wrenches ``w_ext`` (N, 3), world, about the COM; at the largest friction margin up
        to ``forces.target_margin`` that each state allows."""
        f = self.scene.forces
        shape = geometry.object_shape(self.scene.object.shape)
        G, points, normals = geometry.evaluate(
            _grasp_matrices, jnp.asarray(poses), shape, jnp.asarray(u), self.model.com_object
        )
        slips = np.sign(np.asarray(advances, np.float64))
        slips = np.where(slips == 0.0, 1.0, slips)
        torque_limits = torque_maps = None
        limited = [a.max_torque is not None for a in self.scene.agents]
        if f.torque_limits and any(limited):
            torque_limits = np.array(
                [
                    a.max_torque if a.max_torque is not None else [np.inf] * len(a.links)
                    for a in self.scene.agents
                ],
                np.float64,
            )
            arms = geometry.stacked_arms(self.scene.agents)
            torque_maps = torque_maps_from(arms, np.asarray(q), points, normals)
        return refine_segment_forces(
            G,
            np.asarray(w_ext),
            np.asarray(self.model.mu),
            np.asarray(modes),
            slips,
            f.min_normal_force,
            f.max_normal_force,
            backend=f.solver,
            torque_limits=torque_limits,
            torque_maps=torque_maps,
            target_margin=f.target_margin,
        )

    # ------------------------------------------------------------------ baselines

    def _baselines(self, run: _Run, iterations: int) -> Baselines:
        """Random selection (``chains`` random candidates per iteration, best so far) and
        greedy descent (``T = 0``) from the annealer's start chains, on the same energy
        and budget. Each one's best candidate goes through the annealer's float64
        judgement, outside its timing."""
        s = self.settings
        t0 = time.perf_counter()
        search = self._random_search(run, iterations)
        random_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        greedy_final, greedy = self._run_blocks(
            run,
            run.start,
            jnp.uint32(int(run.seed) ^ 0x0F0F0F0F),
            np.zeros(iterations),
            self._ones(),
            np.full(iterations, s.proposal_scale),
            None,
        )
        greedy = np.asarray(jax.block_until_ready(greedy))
        greedy_s = time.perf_counter() - t0

        def judge(X, modes):
            return self._judge(run, X, modes, {})

        random_result = _baseline_result(
            judge(search.X, search.modes), search.X, search.modes, search.kernel_energy
        )
        best, X, modes = _best_candidate(greedy_final)
        kernel_energy = float(np.asarray(greedy_final.best_energy)[best])
        greedy_result = _baseline_result(judge(X, modes), X, modes, kernel_energy)
        return Baselines(search.energies, greedy, random_s, greedy_s, random_result, greedy_result)

    def _random_search(self, run: _Run, iterations: int) -> _RandomSearch:
        """Random selection: ``chains`` random candidates per draw, ``iterations`` draws;
        the best one drawn again from its (seed, draw) counter."""
        s = self.settings
        K, n, C = s.steps_per_segment, self.n, s.chains
        seed, timings = run.seed, run.timings
        energies = []
        lam0 = self._by_chain(jnp.zeros((K + 1, 2 * n, C), self.dtype))
        scale = jnp.asarray(s.proposal_scale, self.dtype)
        for draw in range(iterations):
            args = (
                run.problem,
                run.weights,
                *self._replicated((seed, jnp.int32(draw), scale, run.min_holding)),
                lam0,
            )
            random_energies, compile_s = EXECUTABLES.get(
                "random", _random_function(self.options, (K, n, C)), self.options, *args
            )
            timings["compile_s"] += compile_s
            energies.append(random_energies(*args))
        energies = np.asarray(jnp.concatenate(energies), np.float64)
        finite = np.isfinite(energies)
        energies = np.where(finite, energies, np.inf)
        index = int(np.argmin(energies))
        draw, chain = divmod(index, C)
        args = (seed, jnp.int32(draw), scale, run.min_holding)
        regenerate, compile_s = EXECUTABLES.get(
            "random_candidates", _random_candidates_function((K, n, C)), (K, n, C), *args
        )
        timings["compile_s"] += compile_s
        X, modes = regenerate(*args)
        X = np.asarray(X[:, :, chain], np.float64).T
        modes = np.where(X == 0.0, FIXED, np.asarray(modes[:, :, chain]).T)
        return _RandomSearch(
            energies=energies,
            X=X,
            modes=modes,
            chain=chain,
            kernel_energy=float(energies[index]),
            nonfinite=int(np.count_nonzero(~finite)),
            nonfinite_chains=int(np.count_nonzero(~finite.reshape(iterations, C).all(axis=0))),
        )


@dataclass(frozen=True)
class _RandomSearch:
    energies: np.ndarray
    """(iterations * chains,) every draw's energy in draw order; non-finite as inf."""
    X: np.ndarray
    modes: np.ndarray
    chain: int
    kernel_energy: float
    nonfinite: int
    nonfinite_chains: int


def _baseline_result(judged: dict, X, modes, kernel_energy) -> BaselineResult:
    return BaselineResult(
        judged["status"], judged["reason"], X, modes, judged["energy"], float(kernel_energy)
    )


# ---------------------------------------------------------------------- kernels


def _start_function(options):
    def start(problem, weights, X, modes, lam):
        return chain_annealer.start(problem, weights, X, modes, lam, options)

    return start


def _block_function(options):
    def block(
        problem, weights, state, seed, first, temperatures, ladder, scales, flip, holding, active
    ):
        return chain_annealer.anneal_block(
            problem,
            weights,
            state,
            seed,
            first,
            temperatures,
            ladder,
            scales,
            flip,
            holding,
            width=2,
            options=options,
            active=active,
        )

    return block


def _random_function(options, shape):
    def random_energies(problem, weights, seed, draw, scale, holding, lam):
        X, modes = chain_annealer.random_candidates(seed, draw, shape, scale, scale.dtype, holding)
        return chain_annealer.evaluate(problem, weights, X, modes, lam, options).energy

    return random_energies


def _random_candidates_function(shape):
    def candidates(seed, draw, scale, holding):
        return chain_annealer.random_candidates(seed, draw, shape, scale, scale.dtype, holding)

    return candidates


def _exact_evaluation(segment, model, weights, contacts, q, X, modes):
    rollout = planar_rollout.rollout(segment, contacts, q, X, modes)
    terms = planar_energy.candidate_energy(
        segment,
        model,
        weights,
        contacts,
        q,
        X,
        modes,
        jnp.zeros(2 * X.shape[0], X.dtype),
        force_iterations=300,
    )
    return rollout, terms


def _grasp_matrices(poses, shape, u, com_object):
    def one(T, u_step):
        points, normals, _ = jax.vmap(lambda ui: planar_contact.contact_frame(T, shape, ui))(u_step)
        com = T[:2] + se2.rotation(T[2]) @ com_object
        return planar_contact.grasp_matrix(points - com, normals), points, normals

    return jax.vmap(one)(poses, u)


def _best_candidate(chains: chain_annealer.ChainState):
    """(chain index, X (n, K) float64, modes (n, K)) of the lowest best energy."""
    best = int(np.argmin(np.asarray(chains.best_energy)))
    X = np.asarray(chains.best_X[:, :, best], np.float64).T
    modes = np.asarray(chains.best_modes[:, :, best]).T
    # Rolling or sliding without moving is no relative motion: call it fixed.
    modes = np.where(X == 0.0, FIXED, modes)
    return best, X, modes


def _fingertip_turn_violation(rollout, names, X, modes, tip_radius) -> str:
    """The first step whose fingertip turn the joints do not realise, or ""; steps are
    named by the state they reach (like every other check).

    The IK meets the fingertip's orientation only modulo 2 pi, so a step that asks for a
    turn beyond pi can be met by joints that go the short way round, each by less than
    ``max_joint_step``: the joint-step check passes while the arm does not perform the
    roll (``reconfig verify`` then finds the rolling kinematics off by a fingertip
    circumference). Two checks close that gap (``planar_rollout.fingertip_turn_residuals``
    is the energy's form of both):

    - the fingertip's world turn fixed by the contact state (unwrapped) against the arm's
      FK turn ``sum(dq)``: they must agree to a whole number of turns, which must be 0;
    - a rolling contact's travel on the fingertip disc, ``|ds_o| / r_f``, must stay within
      half a turn (pi rad) per step: sampled states show that angle only modulo 2 pi.
    """
    contact_turn = np.diff(np.asarray(rollout.tip_poses)[..., 2], axis=0)  # (K, n)
    joint_turn = np.diff(np.sum(np.asarray(rollout.q), axis=-1), axis=0)
    lost = 2.0 * math.pi * np.abs(np.round((contact_turn - joint_turn) / (2.0 * math.pi)))
    bad = np.argwhere(~(lost <= JOINT_LIMIT_TOLERANCE))
    if bad.size:
        k, i = bad[0]
        return (
            f"step {k + 1}: agent {names[i]!r} turns its fingertip by {joint_turn[k, i]:.3f} "
            f"rad with its joints where its contact turns it by {contact_turn[k, i]:.3f} rad "
            f"(the IK met the orientation modulo 2 pi: {lost[k, i]:.2e} rad lost in the step "
            f"from {k})"
        )
    rolled = np.where(np.asarray(modes) == ROLL, np.abs(X), 0.0).T
    rolled = rolled / np.asarray(tip_radius)[None]  # (K, n) rad of the fingertip disc
    bad = np.argwhere(~(rolled <= math.pi))
    if bad.size:
        k, i = bad[0]
        return (
            f"step {k + 1}: agent {names[i]!r} rolls {abs(X[i, k]):.2e} m in the step from "
            f"{k}, {rolled[k, i]:.2f} rad of its fingertip: more than half a turn (pi rad), "
            "which sampled states cannot tell from a shorter roll the other way"
        )
    return ""


def _geometric_violation(rollout, names, max_joint_step: float, X, modes, tip_radius) -> str:
    """The first violated geometric constraint of a float64 rollout of the candidate
    ``X`` (n, K) m, ``modes`` (n, K), with fingertip radii ``tip_radius`` (n,) m, or ""."""
    jumps = np.max(np.abs(np.diff(np.asarray(rollout.q), axis=0)), axis=2) - max_joint_step
    jumps = np.concatenate([np.zeros_like(jumps[:1]), jumps])  # indexed by the step reached
    checks = [
        ("cannot reach its fingertip pose (miss {v:.2e} m)", rollout.reach_error, REACH_TOLERANCE),
        ("exceeds a joint limit by {v:.2e} rad", rollout.joint_limit_excess, JOINT_LIMIT_TOLERANCE),
        (
            f"turns a joint by {{v:.2e}} rad more than max_joint_step ({max_joint_step} rad) "
            "in one step",
            jumps,
            JOINT_LIMIT_TOLERANCE,
        ),
        ("penetrates the object by {v:.2e} m", -rollout.object_clearance, PENETRATION_TOLERANCE),
        ("penetrates an obstacle by {v:.2e} m", -rollout.obstacle_clearance, PENETRATION_TOLERANCE),
    ]
    # Written as "not within tolerance", so a NaN residual is a violation too.
    for message, values, tolerance in checks:
        bad = np.argwhere(~(np.asarray(values) <= tolerance))
        if bad.size:
            k, i = bad[0]
            return f"step {k}: agent {names[i]!r} " + message.format(v=values[k, i])
    turn = _fingertip_turn_violation(rollout, names, X, modes, tip_radius)
    if turn:
        return turn
    pairs = np.argwhere(~(-np.asarray(rollout.agent_clearance) <= PENETRATION_TOLERANCE))
    if pairs.size:
        k, i, j = pairs[0]
        depth = -rollout.agent_clearance[k, i, j]
        return f"step {k}: agents {names[i]!r} and {names[j]!r} overlap by {depth:.2e} m"
    bad = np.argwhere(~(-np.asarray(rollout.object_obstacle_clearance) <= PENETRATION_TOLERANCE))
    if bad.size:
        k = bad[0][0]
        depth = -rollout.object_obstacle_clearance[k]
        return f"step {k}: the object penetrates an obstacle by {depth:.2e} m"
    return ""
