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


def default_weights(dtype=jnp.float32) -> EnergyWeights:
    """Weights that rank any hard violation far above any soft cost."""
    values = (1e3, 1.0, 1e2, 10.0, 0.005, 1.0, 0.1, 0.01, 1.0, 0.5, 0.1)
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
    soft term times its own weight."""
    return (
        weights.hard * (parts.reach + parts.joint_limits + parts.penetration + parts.force)
        + weights.sliding * parts.sliding
        + weights.smoothness * parts.smoothness
        + weights.clearance * parts.clearance_shortfall
        + weights.joint_margin * parts.joint_margin_shortfall
        + weights.quality * parts.quality
        + weights.friction_margin * parts.friction_margin
    )
