"""The annealing driver both worlds' local planners share (MODEL.md §7).

Dimension free: the compiled-executable cache (:data:`EXECUTABLES`), the schedule
(geometric temperatures from ``T_0`` down to ``final_temperature_ratio * T_0``, proposal
scales shrinking with them by ``proposal_shrink``), ``T_0`` calibrated from a
quantile of the energy rises of uphill moves (``temperature_quantile``, the median by
default),
the parallel-tempering ladder, the block loop with its progress callback and early stop,
and the result fields every local plan has (:class:`AnnealingResult`). The worlds
(``reconfig.planar.local_planner``, ``reconfig.spatial.local_planner``) build their
problems, call their kernels and judge their candidates.

Energies are the kernels' energy units; temperatures are in the same units.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np

from reconfig.config.settings import AnnealerSettings

# T_0 accepts an uphill rise of the calibration quantile (settings.temperature_quantile)
# with this probability.
INITIAL_ACCEPTANCE = 0.8
# Proposals shrink with the temperature (settings.proposal_shrink is the exponent), down to
# no less than this fraction of proposal_scale.
MIN_SCALE_FRACTION = 0.05
# Parallel tempering: rungs per group of chains, spanning the schedule's cooling ratio.
TEMPERING_RUNGS = 8
# Early stop: the best energy "stalls" when it falls by less than this fraction.
STALL_FRACTION = 0.01
# Adaptive proposals (settings.target_acceptance): after each block the proposal scales'
# factor is multiplied by exp(ADAPT_GAIN * (acceptance - target)), kept within these bounds.
ADAPT_GAIN = 2.0
ADAPT_BOUNDS = (0.05, 20.0)
# A swap-rate ladder (settings.tempering_ladder "swap_rates"): the gain of each gap's log
# width on its swap rate's difference from the mean.
LADDER_GAIN = 1.0


class ExecutableCache:
    """Ahead-of-time compiled functions keyed by a name, a hashable ``static`` (what the
    function closes over) and their arguments' tree structure, shapes, dtypes and how
    many devices each spans (one, or split over several); kept for the process.
    ``compile_count`` counts compilations."""

    def __init__(self):
        self._cache: dict = {}
        self.compile_count = 0

    def get(self, name: str, function, static, *args):
        """(executable, compile seconds) of ``function`` for ``args``; 0.0 s on a hit."""
        leaves, tree = jax.tree_util.tree_flatten(args)
        key = (name, static, tree, tuple(map(_layout, leaves)))
        hit = self._cache.get(key)
        if hit is not None:
            return hit, 0.0
        t0 = time.perf_counter()
        compiled = jax.jit(function).lower(*args).compile()
        self.compile_count += 1
        self._cache[key] = compiled
        return compiled, time.perf_counter() - t0

    def caller(self, function, timings: dict, name: str | None = None, static=None):
        """``function`` as a callable that runs its executable for its arguments (named
        ``function.__name__`` unless ``name``); compile seconds add to
        ``timings["compile_s"]``."""

        def call(*args):
            run, seconds = self.get(name or function.__name__, function, static, *args)
            timings["compile_s"] = timings.get("compile_s", 0.0) + seconds
            return run(*args)

        return call


def _layout(x) -> tuple:
    """(shape, dtype, devices spanned) of an argument, as :class:`ExecutableCache` keys it."""
    devices = len(x.sharding.device_set) if isinstance(x, jax.Array) else 1
    return np.shape(x), jnp.asarray(x).dtype, devices


EXECUTABLES = ExecutableCache()
"""The process's one executable cache (both worlds)."""


# ---------------------------------------------------------------------- schedule


def block_count(settings: AnnealerSettings) -> int:
    """Blocks of ``block_iterations`` that cover ``iterations`` (at least one)."""
    return max(1, math.ceil(settings.iterations / settings.block_iterations))


def cooling_fractions(iterations: int) -> np.ndarray:
    """(iterations,) how far along the schedule each iteration is, 0 to 1."""
    return np.arange(iterations) / max(iterations - 1, 1)


def geometric_temperatures(T0: float, ratio: float, iterations: int) -> np.ndarray:
    """(iterations,) ``T0 * ratio**fraction``: geometric cooling to ``ratio * T0``."""
    return T0 * ratio ** cooling_fractions(iterations)


def proposal_scales(
    scale: float, relative: np.ndarray, exponent: float, floor_first: bool = False
) -> np.ndarray:
    """Proposal scales (units of ``scale``) per iteration at ``relative`` temperatures
    (``T / T_0``): ``scale * max(relative**exponent, MIN_SCALE_FRACTION)``, or with
    ``floor_first`` ``scale * max(relative, MIN_SCALE_FRACTION)**exponent``; exponent 0
    (``annealer.proposal_shrink``'s default) keeps every proposal at ``scale``."""
    relative = np.asarray(relative, np.float64)
    if exponent == 0.0:
        return np.full(relative.shape, float(scale))
    if floor_first:
        return scale * np.maximum(relative, MIN_SCALE_FRACTION) ** exponent
    return scale * np.maximum(relative**exponent, MIN_SCALE_FRACTION)


def calibrated_temperature(dE: np.ndarray, quantile: float) -> float | None:
    """``T_0`` accepting :data:`INITIAL_ACCEPTANCE` of an uphill rise of the ``quantile``
    of the uphill moves whose energy rises are ``dE``: ``q-quantile(uphill dE) /
    -ln(acceptance)``; None when no move is a finite rise.

    Most uphill proposals break a hard constraint (rises of about ``hard`` = 1e3 energy
    units): the median (``annealer.temperature_quantile``'s default 0.5) starts hot
    enough to leave one behind, a low quantile starts on the soft terms' scale."""
    uphill = dE[np.isfinite(dE) & (dE > 0)]
    if uphill.size == 0:
        return None
    return float(np.quantile(uphill, quantile) / -math.log(INITIAL_ACCEPTANCE))


def cold_factors(chains: int, share: float, factor: float) -> np.ndarray:
    """(chains,) each chain's temperature factor in plain annealing: ``factor`` for
    ``floor(chains * share)`` chains spread evenly over the chains (every second one at
    share 0.5, so both kinds of start candidate run cold and hot), 1 for the rest.

    The cold chains follow the schedule ``factor`` times colder: at the default 0.01 they
    search on the soft terms' scale from the start, as greedy descent does, while the
    others start hot enough to leave a hard-constraint violation behind."""
    c = np.arange(chains)
    cold = np.floor((c + 1) * share) > np.floor(c * share)
    return np.where(cold, factor, 1.0)


def final_descent_blocks(settings: AnnealerSettings, blocks: int) -> int:
    """Blocks at the end of a ``blocks``-block schedule run at ``T = 0`` from each
    chain's best (``annealer.final_descent`` of the iterations, rounded to whole blocks;
    never the first block, so some annealing is left)."""
    return min(round(settings.final_descent * blocks), blocks - 1)


def with_final_descent(
    temperatures: np.ndarray, settings: AnnealerSettings, block_iterations: int
) -> np.ndarray:
    """``temperatures`` (iterations,) with its last :func:`final_descent_blocks` blocks at
    0 (greedy descent: only downhill proposals are accepted); as they are for a baseline
    (``method`` other than "annealing")."""
    blocks = len(temperatures) // block_iterations
    descent = final_descent_blocks(settings, blocks) * block_iterations
    temperatures = np.array(temperatures, np.float64)
    if descent and settings.method == "annealing":
        temperatures[-descent:] = 0.0
    return temperatures


def restart_sources(best_before: np.ndarray, best_after: np.ndarray) -> np.ndarray | None:
    """(C,) the chain whose best candidate each chain continues from after a block, from
    every chain's best energy before and after it: itself, or the chain of the lowest best
    energy for a chain whose best stalled over the block (:func:`stalled`) and is not the
    lowest itself; None when no chain restarts."""
    C = best_after.shape[0]
    finite = np.where(np.isfinite(best_after), best_after, np.inf)
    leader = int(np.argmin(finite))
    stuck = stalled(best_before, best_after) & (finite > finite[leader])
    if not np.isfinite(finite[leader]) or not np.any(stuck):
        return None
    return np.where(stuck, leader, np.arange(C))


def from_best_candidates(chains, source: np.ndarray, chain_axis: int):
    """``chains`` (a ``kernels.annealer.Chain`` or a chain-minor ``ChainState``, chains on
    ``chain_axis`` of every field) with chain ``c`` continuing from chain ``source[c]``'s
    best candidate (its ``X``, modes, energy and NNLS weights); each chain's own best, and
    its counters, stay its own. Host arrays: the planner places them."""

    def take(field):
        return np.take(np.asarray(field), source, axis=chain_axis)

    return chains._replace(
        X=take(chains.best_X),
        modes=take(chains.best_modes),
        energy=take(chains.best_energy),
        lam=take(chains.lam),
    )


def block_restarts(settings: AnnealerSettings, blocks: int, chain_axis: int):
    """``between(chains, block) -> chains``, the moves the annealer makes before each
    block of a ``blocks``-block schedule (for :func:`anneal_blocks`): at the first block of
    the final descent (:func:`final_descent_blocks`) every chain goes back to its own best
    candidate, and before each later block a chain whose best stalled over the last block
    restarts from the population's best (:func:`restart_sources`), as it does before every
    block but the first with ``annealer.restart_stalled``. None when neither applies, and
    for a baseline (``method`` other than "annealing")."""
    descent_from = blocks - final_descent_blocks(settings, blocks)
    restart = settings.restart_stalled
    if settings.method != "annealing" or (descent_from == blocks and not restart):
        return None
    previous = None  # every chain's best energy before the last block

    def between(chains, block):
        nonlocal previous
        best = np.asarray(chains.best_energy, np.float64)
        source = None
        if block == descent_from:
            source = np.arange(best.shape[0])
        elif (restart or block > descent_from) and previous is not None:
            source = restart_sources(previous, best)
        previous = best
        return chains if source is None else from_best_candidates(chains, source, chain_axis)

    return between


class ProposalAdaptation:
    """The factor on every proposal scale, adapted after each block toward
    ``annealer.target_acceptance``: ``factor *= exp(ADAPT_GAIN * (rate - target))``, with
    ``rate`` the block's accepted share of proposals over every chain, within
    ``ADAPT_BOUNDS`` (a Robbins-Monro step on the log scale: too many acceptances mean
    steps too timid, too few steps too bold)."""

    def __init__(self, target: float, proposals_per_block: int):
        self.target = target
        self.proposals_per_block = proposals_per_block
        self.factor = 1.0
        self.factors: list[float] = []
        """The factor each block ran with, in order."""
        self._accepted: float | None = None

    @classmethod
    def for_settings(cls, settings: AnnealerSettings) -> ProposalAdaptation | None:
        """The adaptation of ``settings`` (None when ``target_acceptance`` is 0, and for
        a baseline: ``method`` other than "annealing")."""
        if settings.method != "annealing" or settings.target_acceptance <= 0.0:
            return None
        return cls(settings.target_acceptance, settings.chains * settings.block_iterations)

    def start(self, chains) -> None:
        """Count acceptances from ``chains`` on (before the first block)."""
        self._accepted = float(np.sum(np.asarray(chains.accepted)))

    def ran(self, chains) -> None:
        """A block ran at :attr:`factor` and left ``chains``: adapt the factor."""
        accepted = float(np.sum(np.asarray(chains.accepted)))
        rate = (accepted - (self._accepted or 0.0)) / self.proposals_per_block
        self._accepted = accepted
        self.factors.append(self.factor)
        self.factor = float(
            np.clip(self.factor * math.exp(ADAPT_GAIN * (rate - self.target)), *ADAPT_BOUNDS)
        )


def tempering_ladder(chains: int, ratio: float) -> tuple[int, np.ndarray]:
    """(rungs, (chains,) each chain's temperature factor): ``min(TEMPERING_RUNGS, chains)``
    rungs from 1 to ``1 / ratio`` (geometric), repeated over the chains."""
    rungs = min(TEMPERING_RUNGS, chains)
    rung_values = (1.0 / ratio) ** (np.arange(rungs) / max(rungs - 1, 1))
    return rungs, np.resize(rung_values, chains)


class LadderAdaptation:
    """A tempering ladder placed by measured swap rates (``annealer.tempering_ladder =
    "swap_rates"``): the rungs keep their ends (1 and ``1 / ratio``), and after each
    replica exchange every attempted gap between neighbouring rungs has its log width
    multiplied by ``exp(LADDER_GAIN * (rate - mean rate))`` (the mean over the attempted
    gaps), the widths then scaled back to span the ladder. Gaps whose pairs swap often
    widen, those that rarely swap narrow, toward equal swap rates along the ladder (the
    placement that lets a state travel the whole ladder soonest)."""

    def __init__(self, chains: int, ratio: float):
        self.rungs = min(TEMPERING_RUNGS, chains)
        self.chains = chains
        self.span = math.log(1.0 / ratio)
        self.gaps = np.full(self.rungs - 1, self.span / max(self.rungs - 1, 1))
        self.swap_rates: list[np.ndarray] = []
        """Per exchange, each gap's swap rate (NaN where it was not attempted)."""

    @property
    def values(self) -> np.ndarray:
        """(rungs,) the rungs' temperature factors, from 1 up."""
        return np.exp(np.concatenate([[0.0], np.cumsum(self.gaps)]))

    @property
    def rung_of(self) -> np.ndarray:
        """(chains,) each chain's temperature factor (chain ``c`` on rung ``c % rungs``)."""
        return np.resize(self.values, self.chains)

    def exchanged(self, partner: np.ndarray, swapped: np.ndarray) -> None:
        """An exchange with partner list ``partner`` (C,) swapped the chains ``swapped``
        (C,) bool: adapt the gaps it attempted."""
        index = np.arange(self.chains)
        left = partner > index  # one entry per attempted pair, its lower rung's chain
        gap = index[left] % self.rungs
        tried = np.bincount(gap, minlength=self.rungs - 1)[: self.rungs - 1]
        swaps = np.bincount(gap, weights=swapped[left], minlength=self.rungs - 1)
        with np.errstate(invalid="ignore"):
            rate = swaps[: self.rungs - 1] / tried
        self.swap_rates.append(rate)
        attempted = tried > 0
        if attempted.sum() < 1:
            return
        step = LADDER_GAIN * (rate[attempted] - np.mean(rate[attempted]))
        self.gaps[attempted] *= np.exp(step)
        self.gaps *= self.span / np.sum(self.gaps)


# ---------------------------------------------------------------------- blocks


def stalled(old, new):
    """The best energy fell from ``old`` to ``new`` by less than :data:`STALL_FRACTION`
    of ``old`` (NaN counts as stalled); elementwise for arrays."""
    return np.logical_not(new < (1.0 - STALL_FRACTION) * old)


def stalled_by_difference(old: float, new: float) -> bool:
    """:func:`stalled` written ``old - new < STALL_FRACTION * |old|`` (NaN is not
    stalled): the spatial planner's form, kept so its plans stay the same."""
    return old - new < STALL_FRACTION * abs(old)


def should_stop(
    settings: AnnealerSettings,
    bests: list[float],
    admissible: Callable[[], bool],
    stall: Callable[[float, float], bool] = stalled,
) -> bool:
    """Early stop after a block (``bests``: the best energy after each block so far): the
    best is down to ``stop_energy``, or it has stalled over ``patience_blocks`` blocks and
    ``admissible()`` (asked only then) says the best candidate is admissible."""
    if bests[-1] <= settings.stop_energy:
        return True
    patience = settings.patience_blocks
    if not patience or len(bests) <= patience or not stall(bests[-1 - patience], bests[-1]):
        return False
    return admissible()


def anneal_blocks(chains, blocks: int, step, stop=None, on_block=None, between=None):
    """Run ``step(chains, block) -> (chains, trace)`` block after block; returns the last
    chains and the list of traces. ``between(chains, block) -> chains`` (for example
    :func:`block_restarts`) runs before each block. With ``stop`` or ``on_block``, the
    best energy over the chains (``chains.best_energy``) is read after each block:
    ``on_block(block, blocks, best_energy)`` reports it (block counted from 1), and
    ``stop(chains, bests)`` (bests: the best energy after each block so far) ends the run
    before the last block when it returns True."""
    traces, bests = [], []
    for block in range(blocks):
        if between is not None:
            chains = between(chains, block)
        chains, trace = step(chains, block)
        traces.append(trace)
        if stop is None and on_block is None:
            continue
        bests.append(float(jnp.min(chains.best_energy)))
        if on_block is not None:
            on_block(block + 1, blocks, bests[-1])
        if stop is not None and block + 1 < blocks and stop(chains, bests):
            break
    return chains, traces


def stepped_block(
    chains, propose_keys, accept_keys, temperatures, scales, propose, evaluate, advance
):
    """One block of Metropolis iterations of every chain driven from the host, two
    compiled calls per iteration: ``evaluate(X, modes, chains.lam) -> (energy, lam)`` of
    the proposals, then ``advance(chains, X, modes, energy, lam, accept_keys[:, i],
    temperatures[:, i], propose_keys[:, i + 1], scales[i + 1]) -> (chains, energy, X,
    modes)``: the Metropolis tests and the next iteration's proposals from the chains
    they leave (``kernels.annealer.metropolis`` and ``propose`` vmapped over the chains;
    after the last iteration a proposal nobody evaluates). The first proposals are
    ``propose(chains, propose_keys[:, 0], scales[0]) -> (X, modes)``. Keys (C, B, 2) from
    ``kernels.annealer.iteration_keys`` per chain, ``temperatures`` (C, B), ``scales``
    (B,). Returns (chains, trace (C, B)): the iterations ``kernels.annealer.anneal``'s
    scan runs, with the energy evaluation an executable of its own, so the planner's one
    batch evaluator (also behind its start, calibration and judgement) is the only large
    compilation."""
    B = temperatures.shape[1]
    X, modes = propose(chains, propose_keys[:, 0], scales[0])
    trace = []
    for i in range(B):
        energy, lam = evaluate(X, modes, chains.lam)
        following = min(i + 1, B - 1)
        chains, e, X, modes = advance(
            chains,
            X,
            modes,
            energy,
            lam,
            accept_keys[:, i],
            temperatures[:, i],
            propose_keys[:, following],
            scales[following],
        )
        trace.append(e)
    return chains, jnp.stack(trace, axis=1)


# ---------------------------------------------------------------------- results


def status_of(reason: str) -> str:
    """ "admissible" when ``reason`` is empty, else "inadmissible"."""
    return "inadmissible" if reason else "admissible"


@dataclass(frozen=True, kw_only=True)
class AnnealingResult:
    """What every local plan of one segment says, whatever its world."""

    status: str
    """"admissible" or "inadmissible"."""
    reason: str
    """"" when admissible; else the first violated constraint (step, agent, amount)."""
    X: np.ndarray
    """The best candidate's relative velocity matrix (n, K, ...) per step (the world's
    units: m of contact advance, or rad of rolling turn)."""
    modes: np.ndarray
    """(n, K) FIXED, ROLL, SLIDE (``kernels.planar.contact``)."""
    energy: float
    """The best candidate's energy re-evaluated in the judgement (float64)."""
    terms: dict
    """Float64 energy parts (reach, joint limits, penetration, force, ...)."""
    traces: np.ndarray
    """(iterations, chains) every chain's energy after each iteration."""
    temperatures: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """(iterations,) the schedule (zeros for greedy descent and random selection)."""
    timings: dict = field(default_factory=dict)
    """Seconds per stage (compile_s, anneal_s, refine_s, total_s, ...)."""
    nonfinite_proposals: int = 0
    """Candidates whose kernel energy was NaN or infinite: never accepted, never chosen."""
    proposal_factors: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """(blocks run,) the factor on the proposal scales each block ran with
    (:class:`ProposalAdaptation`; ones without ``annealer.target_acceptance``, empty for
    random selection)."""

    @property
    def admissible(self) -> bool:
        return self.status == "admissible"
