"""Contact modes of every world (MODEL.md §2.4): the integer codes the kernels, plans and
figures share, and the rule that keeps enough contacts holding.

A mode says how a contact moves from one step to the next: ``FIXED`` (neither slides
nor rolls), ``ROLL`` (rolls without slipping) or ``SLIDE`` (slips along the surface).
``MODE_NAMES[mode]`` is its name in plan files; ``MODE_COUNT`` is how many there are (a
random mode is uniform in ``range(MODE_COUNT)``).

Fixed and rolling contacts *hold*: a fingertip that tracks its path pins the object's
point under it. A sliding one only presses, with its Coulomb force. With fewer than two
holding contacts in a step, nothing pins the object's turn about the one that holds (in
space, about the line through two): the plan's forces balance there only exactly, and
a replay in a physics engine loses the object at such steps (``planner.
min_holding_contacts``; README "Model and assumptions"). :func:`keep_holding` is the
rule the proposals obey.
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array

FIXED, ROLL, SLIDE = 0, 1, 2
MODE_NAMES = ("fixed", "roll", "slide")
MODE_COUNT = len(MODE_NAMES)


def holding_count(modes: Array, agent_axis: int) -> Array:
    """How many contacts hold (fixed or rolling) in each step: ``modes`` summed over
    ``agent_axis``."""
    return jnp.sum(modes != SLIDE, axis=agent_axis)


def keep_holding(new: Array, old: Array, required: Array, agent_axis: int) -> Array:
    """``new`` modes, except in the steps where fewer than ``required`` contacts (at
    most every contact) would hold and fewer than in ``old``: those steps keep ``old``.
    A chain whose steps all hold ``required`` keeps them so; one that does not can only
    gain holding contacts. ``required`` 0 allows any modes."""
    need = jnp.minimum(required, new.shape[agent_axis])
    after, before = holding_count(new, agent_axis), holding_count(old, agent_axis)
    allowed = (after >= need) | (after >= before)
    return jnp.where(jnp.expand_dims(allowed, agent_axis), new, old)
