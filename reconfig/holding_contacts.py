"""The judgement's check of ``planner.min_holding_contacts`` (``kernels.modes``).

The proposals keep every step's holding contacts (fixed or rolling) at the setting or
above; this is the float64 judgement's own check of the chosen candidate, so a motion
that breaks the rule is never admitted, whichever search produced it.
"""

from __future__ import annotations

import numpy as np

from kernels.modes import SLIDE


def holding_violation(modes: np.ndarray, required: int) -> str:
    """ "" when every step of ``modes`` (n, K: contacts by steps) holds at least
    ``min(required, n)`` contacts; else the first step that does not, as a reason."""
    modes = np.asarray(modes)
    need = min(int(required), modes.shape[0])
    holding = (modes != SLIDE).sum(axis=0)
    short = np.flatnonzero(holding < need)
    if short.size == 0:
        return ""
    k = int(short[0])
    return (
        f"step {k}: {int(holding[k])} contact(s) hold (fixed or rolling) where "
        f"planner.min_holding_contacts needs {need}"
    )
