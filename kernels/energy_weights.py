"""The annealer's energy weights and the weighted sum of an energy's parts (MODEL.md §7).

Shared by the planar readable energy (``kernels.planar.energy``) and the planar
chain-minor energy (``kernels.planar.chain.energy``). Weights are traced values, so a
sweep over them does not recompile.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
from jax import Array


class EnergyWeights(NamedTuple):
    """Energy weights (traced: changing them does not recompile)."""

    hard: Array  # weight of every hard residual (per m, rad or N)
    sliding: Array  # per m of sliding
    smoothness: Array  # per m^2 of step-to-step change of X
    clearance: Array  # per m of clearance missing below ``clearance_margin``
    clearance_margin: Array  # m
    joint_margin: Array  # per rad of joint-limit margin missing below ``joint_margin_threshold``
    joint_margin_threshold: Array  # rad
    quality: Array  # per N of end-of-segment disturbance residual
    disturbance: Array  # N, size of the end-of-segment test disturbances
    joint_step: Array  # rad: a joint turning more than this in one step is a hard violation
    friction_margin: Array  # per N of NNLS residual in the holding contacts' shrunken cones
    violation: Array  # per hard part above its tolerance (VIOLATION_TOLERANCES), energy units


# A hard part (summed over steps and agents) above these counts as violated: the float64
# judgement's per-step tolerances (``reconfig.planar.local_planner``), times 4 for the
# float32 kernels' rounding; the force residual's is 1e-4 N.
VIOLATION_TOLERANCES = {
    "reach": 4e-4,  # m
    "joint_limits": 4e-6,  # rad
    "penetration": 4e-6,  # m
    "contact_band": 4e-6,  # m (spatial)
    "force": 1e-4,  # N
}


def violated_parts(**hard: Array) -> Array:
    """How many of the hard parts given by name (keys of :data:`VIOLATION_TOLERANCES`)
    exceed their tolerance: a step in the energy (``violation`` times it) that an
    admissible candidate never pays, however small the residual that breaks the rule."""
    count = 0.0
    for name, value in hard.items():
        count = count + jnp.where(value > VIOLATION_TOLERANCES[name], 1.0, 0.0)
    return count


def default_weights(dtype=jnp.float32) -> EnergyWeights:
    """Weights that rank any hard violation far above any soft cost (no violation step:
    ``annealer.violation_weight`` sets it)."""
    values = (1e3, 1.0, 1e2, 10.0, 0.005, 1.0, 0.1, 0.01, 1.0, 0.5, 0.1, 0.0)
    return EnergyWeights(*(jnp.asarray(v, dtype) for v in values))


class EnergyParts(NamedTuple):
    """An energy's parts before weighting, each summed over steps (any batch shape)."""

    reach: Array  # m
    joint_limits: Array  # rad: limits, joint steps, lost fingertip turns, rolls > pi r_f
    penetration: Array  # m, all collision pairs
    force: Array  # N, NNLS residual in the full friction cones (hard)
    sliding: Array  # m
    smoothness: Array  # m^2
    clearance_shortfall: Array  # m below the clearance margin
    joint_margin_shortfall: Array  # rad below the joint-limit margin threshold
    quality: Array  # N, end-of-segment disturbance residuals
    friction_margin: Array  # N, NNLS residual in the holding contacts' shrunken cones (soft)


def weighted_energy(weights: EnergyWeights, parts: EnergyParts) -> Array:
    """The energy from its parts (MODEL.md §7): every hard residual times ``hard``, each
    soft term times its own weight, and ``violation`` per hard part over its tolerance."""
    return (
        weights.hard * (parts.reach + parts.joint_limits + parts.penetration + parts.force)
        + weights.sliding * parts.sliding
        + weights.smoothness * parts.smoothness
        + weights.clearance * parts.clearance_shortfall
        + weights.joint_margin * parts.joint_margin_shortfall
        + weights.quality * parts.quality
        + weights.friction_margin * parts.friction_margin
        + weights.violation
        * violated_parts(
            reach=parts.reach,
            joint_limits=parts.joint_limits,
            penetration=parts.penetration,
            force=parts.force,
        )
    )
