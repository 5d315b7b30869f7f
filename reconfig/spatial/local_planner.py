"""The spatial local planner: how every arm rolls or slides between two spatial subgoals.

The planar planner's method (MODEL.md §6-7) on the spatial kernels: ``chains``
candidate relative velocity matrices ``X`` (n, K, 2) with modes (n, K) are annealed at
once by ``kernels.annealer`` (Metropolis, geometric cooling from a ``T_0`` that accepts
:data:`INITIAL_ACCEPTANCE` of the first uphill moves; ``method = "greedy"`` runs at
``T = 0``, ``"random"`` is the best of ``chains x iterations`` random draws), scored by
``kernels.spatial.energy`` (4-face pyramid force check). The best candidate is rolled out
again and judged step by step, and its contact forces are refined in the EXACT friction
cone on the host (``reconfig.spatial.forces``). A result always says what it reached
and, when no admissible motion was found, why.

Compilation: the segment, start state and schedule are traced arguments of one jitted
block per scene shape, so new segments and seeds reuse it. Float64 throughout.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np

from kernels import annealer
from kernels.planar.contact import FIXED, SLIDE
from kernels.spatial import arm as spatial_arm
from kernels.spatial import contact as spatial_contact
from kernels.spatial import energy as spatial_energy
from kernels.spatial import rollout as spatial_rollout
from reconfig.config import scene as sc
from reconfig.config.settings import AnnealerSettings
from reconfig.planar.local_planner import _EXECUTABLES
from reconfig.spatial import model as sg
from reconfig.spatial.forces import refine_spatial_segment
from reconfig.spatial.placement import initial_state

REACH_TOLERANCE = 1e-4  # m of fingertip miss (position plus tip radius times rotation)
PENETRATION_TOLERANCE = 1e-6  # m
FORCE_TOLERANCE = 1e-3  # N of pyramid residual per step before the exact refinement
INITIAL_ACCEPTANCE = 0.8
START_SCALE = 0.2  # start chains' X spread, in units of the proposal scale
ROTATION_SCALE = 8.0  # rolling entries are rad: proposal_scale (m) / tip radius ~ 8 x


@dataclass(frozen=True)
class SpatialState:
    """Where a segment starts: the object pose (7,), world; the contact states (fields
    with a leading agent axis, NumPy); joint angles (n, L), rad."""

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


@dataclass(frozen=True)
class SpatialPlanResult:
    """The best motion found for one spatial segment."""

    status: str
    """"admissible" or "inadmissible"."""
    reason: str
    X: np.ndarray
    """(n, K, 2) per step: rolling turn (rad) or sliding displacement (m), in ``C_f``."""
    modes: np.ndarray
    """(n, K) FIXED, ROLL, SLIDE."""
    energy: float
    terms: dict
    poses: np.ndarray
    """(K+1, 7) object poses."""
    rollout: spatial_rollout.SpatialRollout
    """NumPy states at every step."""
    forces: np.ndarray | None
    """(K+1, n, 3) refined forces in the object contact frames, N (None if not refined)."""
    end_state: SpatialState
    traces: np.ndarray
    """(iterations, chains) energies."""
    temperatures: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """(iterations,) the schedule (zeros for greedy descent and random selection)."""
    timings: dict = field(default_factory=dict)
    nonfinite_proposals: int = 0

    @property
    def admissible(self) -> bool:
        return self.status == "admissible"


def _block(segment, contacts, q, weights, chains, keys, temperatures, scales, flip):
    energy = spatial_energy.annealer_energy(segment, contacts, q, weights)

    def one(chain, key):
        return annealer.anneal(energy, chain, key, temperatures, scales, flip)

    return jax.vmap(one)(chains, keys)


def _evaluate_batch(segment, contacts, q, weights, X, modes, lam):
    """Energy terms and rollouts of a batch of candidates ``X`` (C, n, K, 2). The one
    executable behind the chains' start, the temperature calibration, random selection
    and the judgement (a batch of copies of the best): one compilation, not four."""

    def one(x, m, l):
        return spatial_energy.candidate_energy(segment, contacts, q, x, m, l, weights)

    return jax.vmap(one)(X, modes, lam)


def _propose_batch(keys, X, modes, scale, flip):
    """A proposal from one candidate per key (``kernels.annealer.propose``)."""
    return jax.vmap(lambda k: annealer.propose(k, X, modes, scale, flip, 2))(keys)


def _step_distances(segment, q, contacts):
    """Per step: every body pair's distance (S, D) and the contacts' band excess (S, n)."""
    distances = jax.vmap(lambda T, qk: spatial_energy.body_distances(segment, T, qk))(
        segment.poses, q
    )
    band = jax.vmap(lambda c: spatial_energy.contact_band_excess(segment, c))(contacts)
    return distances, band


def _compiled(function, timings):
    """``function`` compiled ahead of time for its arguments' shapes (kept for the
    process: ``reconfig.planar.local_planner``'s cache); its compile seconds add to
    ``timings["compile_s"]``."""

    def call(*args):
        run, seconds = _EXECUTABLES.get(function.__name__, function, None, *args)
        timings["compile_s"] = timings.get("compile_s", 0.0) + seconds
        return run(*args)

    return call


class SpatialLocalPlanner:
    """Annealing local planner of a spatial scene (see the module docstring)."""

    def __init__(self, scene: sc.Scene, settings: AnnealerSettings | None = None):
        self.scene = scene
        self.settings = settings if settings is not None else scene.annealer
        self.n = len(scene.agents)
        self._timings = {"compile_s": 0.0}  # replaced per plan() call
        self.weights = spatial_energy.default_weights(
            joint_step=scene.planner.max_joint_step,
            min_normal_force=scene.forces.min_normal_force,
            lever=sg.bounding_radius(scene.object.shape),
        )

    def plan(self, state: SpatialState, target, on_block=None) -> SpatialPlanResult:
        """The best motion from ``state`` to object pose ``target`` (7,)."""
        t_total = time.perf_counter()
        s = self.settings
        K, n, C, B = s.steps_per_segment, self.n, s.chains, s.block_iterations
        timings = {"anneal_s": 0.0, "judge_s": 0.0, "refine_s": 0.0, "compile_s": 0.0}
        self._timings = timings
        poses = sg.segment_poses(state.pose, target, K)
        segment = sg.segment(self.scene, poses)
        contacts = jax.tree_util.tree_map(jnp.asarray, state.contacts)
        q = jnp.asarray(state.q)
        rng = np.random.default_rng(s.seed)
        scale = s.proposal_scale
        X0 = np.zeros((C, n, K, 2))
        modes0 = np.full((C, n, K), FIXED, np.int32)
        X0[1:] = rng.normal(0.0, START_SCALE * scale, X0[1:].shape)
        lam0 = jnp.zeros((C, K + 1, 4 * n))
        t0 = time.perf_counter()
        evaluate = _compiled(_evaluate_batch, timings)
        terms, _ = evaluate(
            segment, contacts, q, self.weights, jnp.asarray(X0), jnp.asarray(modes0), lam0
        )
        e = terms.energy
        X0, modes0 = jnp.asarray(X0), jnp.asarray(modes0)
        chains = annealer.Chain(X0, modes0, e, terms.lam, X0, modes0, e, jnp.zeros(C, jnp.int32))
        blocks = max(1, math.ceil(s.iterations / B))
        key = jax.random.PRNGKey(s.seed)
        flip = jnp.float64(s.mode_flip_probability)
        temperatures = np.zeros(blocks * B)
        if s.method == "random":
            chains, trace_list = self._random(
                evaluate, segment, contacts, q, chains, key, blocks * B, scale
            )
        else:
            if s.method == "greedy":
                T0 = 0.0
            elif s.initial_temperature > 0:
                T0 = s.initial_temperature
            else:
                T0 = self._initial_temperature(evaluate, segment, contacts, q, chains, key, flip)
            fraction = np.arange(blocks * B) / max(blocks * B - 1, 1)
            temperatures = T0 * s.final_temperature_ratio**fraction
            scales = scale * np.maximum(s.final_temperature_ratio**fraction, 0.05) ** 0.5
            trace_list = []
            bests = []
            for b in range(blocks):
                window = slice(b * B, (b + 1) * B)
                keys = jax.random.split(jax.random.fold_in(key, b), C)
                chains, trace = _compiled(_block, timings)(
                    segment,
                    contacts,
                    q,
                    self.weights,
                    chains,
                    keys,
                    jnp.asarray(temperatures[window]),
                    jnp.asarray(scales[window]),
                    flip,
                )
                trace_list.append(np.asarray(trace).T)
                bests.append(float(jnp.min(chains.best_energy)))
                if on_block is not None:
                    on_block(b + 1, blocks, bests[-1])
                if bests[-1] <= s.stop_energy:
                    break
                if s.patience_blocks and len(bests) > s.patience_blocks:
                    old = bests[-1 - s.patience_blocks]
                    if old - bests[-1] < 0.01 * abs(old) and bests[-1] < 1.0:
                        break
        timings["anneal_s"] = time.perf_counter() - t0
        traces = np.concatenate(trace_list, axis=0)
        best = int(jnp.argmin(chains.best_energy))
        X = np.asarray(chains.best_X[best])
        modes = np.asarray(chains.best_modes[best])
        judged = self._judged(state, segment, contacts, q, X, modes, traces, timings, t_total)
        return dataclasses.replace(judged, temperatures=temperatures[: traces.shape[0]])

    def _initial_temperature(self, evaluate, segment, contacts, q, chains, key, flip) -> float:
        """``T_0`` accepting :data:`INITIAL_ACCEPTANCE` of the uphill moves proposed from
        the first chain's start: ``-mean(uphill dE) / ln(acceptance)``."""
        C = chains.X.shape[0]
        keys = jax.random.split(jax.random.fold_in(key, 7919), C)
        scale = jnp.float64(self.settings.proposal_scale)
        X, modes = _compiled(_propose_batch, self._timings)(
            keys, chains.X[0], chains.modes[0], scale, flip
        )
        lam = jnp.broadcast_to(chains.lam[0], chains.lam.shape)
        terms, _ = evaluate(segment, contacts, q, self.weights, X, modes, lam)
        d = np.asarray(terms.energy) - float(chains.energy[0])
        uphill = d[np.isfinite(d) & (d > 0)]
        mean = float(uphill.mean()) if uphill.size else 1e-12
        return max(mean, 1e-12) / -math.log(INITIAL_ACCEPTANCE)

    def _random(self, evaluate, segment, contacts, q, chains, key, iterations, scale):
        """Random selection: every chain draws ``iterations`` independent candidates
        (X Gaussian of standard deviation ``scale``, modes uniform), keeping its best."""
        C = chains.X.shape[0]
        shape = chains.X.shape[1:]
        draws = jax.random.split(key, iterations)
        trace = []
        best_e, best_X, best_m = chains.best_energy, chains.best_X, chains.best_modes
        for it in range(iterations):
            k_x, k_m = jax.random.split(draws[it])
            X = scale * jax.random.normal(k_x, (C, *shape))
            m = jax.random.randint(k_m, (C, *shape[:2]), 0, 3, jnp.int32)
            drawn, _ = evaluate(segment, contacts, q, self.weights, X, m, chains.lam)
            e = jnp.where(jnp.isfinite(drawn.energy), drawn.energy, jnp.inf)
            better = e < best_e
            best_e = jnp.where(better, e, best_e)
            best_X = jnp.where(better[:, None, None, None], X, best_X)
            best_m = jnp.where(better[:, None, None], m, best_m)
            trace.append(np.asarray(e)[None])
        chains = chains._replace(best_energy=best_e, best_X=best_X, best_modes=best_m)
        return chains, trace

    def _judged(self, state, segment, contacts, q, X, modes, traces, timings, t_total):
        t0 = time.perf_counter()
        K, C = X.shape[1], self.settings.chains
        # The batch executable of the chains, on C copies of the best candidate.
        X_b = jnp.broadcast_to(jnp.asarray(X), (C, *X.shape))
        modes_b = jnp.broadcast_to(jnp.asarray(modes), (C, *modes.shape))
        lam = jnp.zeros((C, K + 1, 4 * self.n))
        for _ in range(3):  # converge the NNLS from its own warm start
            terms, rollout = _compiled(_evaluate_batch, timings)(
                segment, contacts, q, self.weights, X_b, modes_b, lam
            )
            lam = terms.lam
        terms = jax.tree_util.tree_map(lambda x: x[0], terms)
        rollout = jax.tree_util.tree_map(lambda x: np.asarray(x[0]), rollout)
        reason = self._geometric_violation(segment, rollout, X, modes)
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
            timings["refine_s"] = time.perf_counter() - t0
            if refined.solved:
                forces = np.asarray(refined.forces)
            else:
                reason = f"forces: {refined.reason}"
        end = SpatialState(
            np.asarray(segment.poses[-1]),
            jax.tree_util.tree_map(lambda x: np.asarray(x[-1]), rollout.contacts),
            np.asarray(rollout.q[-1]),
        )
        timings["total_s"] = time.perf_counter() - t_total
        return SpatialPlanResult(
            status="inadmissible" if reason else "admissible",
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
        tip_r = np.array([a.tip_radius for a in self.scene.agents])
        miss = rollout.position_error + tip_r[None] * rollout.orientation_error
        limit = self.scene.planner.max_joint_step
        steps = miss.shape[0]
        contacts = jax.tree_util.tree_map(jnp.asarray, rollout.contacts)
        distances, band = (
            np.asarray(x)
            for x in _compiled(_step_distances, self._timings)(
                segment, jnp.asarray(rollout.q), contacts
            )
        )
        for k in range(steps):
            for i, name in enumerate(names):
                if miss[k, i] > REACH_TOLERANCE:
                    return (
                        f"step {k}: agent {name!r} cannot reach its fingertip pose (misses by "
                        f"{rollout.position_error[k, i]:.3g} m and "
                        f"{rollout.orientation_error[k, i]:.3g} rad)"
                    )
                if k and np.max(np.abs(rollout.q[k, i] - rollout.q[k - 1, i])) > limit + 1e-12:
                    jump = np.max(np.abs(rollout.q[k, i] - rollout.q[k - 1, i]))
                    return (
                        f"step {k}: agent {name!r} turns a joint by {jump:.3g} rad in one step "
                        f"(planner.max_joint_step = {limit:g})"
                    )
            worst = float(np.min(distances[k]))
            if worst < float(segment.clearance) - PENETRATION_TOLERANCE:
                return (
                    f"step {k}: two bodies are {worst:.3g} m apart, below planner.clearance = "
                    f"{float(segment.clearance):g} m"
                )
            if np.any(band[k] > 0):
                i = int(np.argmax(band[k]))
                return (
                    f"step {k}: agent {names[i]!r}'s contact leaves the cylinder's side by "
                    f"{band[k, i]:.3g} m"
                )
        return ""

    def refine(self, segment, rollout, X_at, modes_at):
        """Exact-cone forces at every step of a rolled-out segment (host QPs); ``X_at``
        (n, S, 2) and ``modes_at`` (n, S) are the motions from each of the S steps. With
        ``forces.torque_limits``, agents' ``max_torque`` bound ``|J^T f|``."""
        modes_at = np.asarray(modes_at).T
        X_at = np.swapaxes(np.asarray(X_at), 0, 1)
        contacts = jax.tree_util.tree_map(jnp.asarray, rollout.contacts)
        G, slips, torque_maps = (
            np.asarray(x)
            for x in _compiled(_grasp_terms, self._timings)(
                segment, contacts, jnp.asarray(rollout.q), jnp.asarray(X_at),
                jnp.asarray(modes_at),
            )
        )  # fmt: skip
        f = self.scene.forces
        limits = [a.max_torque for a in self.scene.agents]
        max_torque = None
        if f.torque_limits and any(m is not None for m in limits):
            L = torque_maps.shape[2]
            max_torque = np.array([m if m is not None else [np.inf] * L for m in limits])
        return refine_spatial_segment(
            G,
            np.asarray(segment.w_ext),
            np.asarray(segment.mu),
            modes_at,
            slips,
            f.min_normal_force,
            f.max_normal_force,
            backend=f.solver,
            torque_maps=torque_maps if max_torque is not None else None,
            max_torque=max_torque,
        )


def _grasp_terms(segment, contacts, q, X_at, modes_at):
    """Per step (S): the grasp matrix (6, 3n), the sliding contacts' unit slips (n, 2) and
    the joint-torque maps (n, L, 3) of contact-frame forces, ``tau = J_lin^T C_o f``."""

    def one(contacts_k, T, q_k, X_k, modes_k):
        G, frames = spatial_energy.step_grasp(segment, contacts_k, T)
        slips = spatial_energy.step_slips(contacts_k, X_k, modes_k)
        maps = joint_torque_maps(segment.arms, q_k) @ frames
        return G, slips, maps

    return jax.vmap(one)(contacts, segment.poses, q, X_at, modes_at)


def joint_torque_maps(arms, q):
    """Per agent (n, L, 3): joint torques (N m) per unit world force (N) applied at the
    fingertip centre, ``J_lin^T`` (the contact point's offset by the tip radius, along
    the force's line for a normal force, is neglected)."""
    return jax.vmap(lambda arm, qi: spatial_arm.jacobian(arm, qi)[:3].T)(arms, q)


__all__ = ["SLIDE", "SpatialLocalPlanner", "SpatialPlanResult", "SpatialState"]
