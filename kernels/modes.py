"""Contact modes of every world (MODEL.md §2.4): the integer codes the kernels, plans and
figures share.

A mode says how a contact moves from one step to the next: ``FIXED`` (neither slides
nor rolls), ``ROLL`` (rolls without slipping) or ``SLIDE`` (slips along the surface).
``MODE_NAMES[mode]`` is its name in plan files; ``MODE_COUNT`` is how many there are (a
random mode is uniform in ``range(MODE_COUNT)``).
"""

from __future__ import annotations

FIXED, ROLL, SLIDE = 0, 1, 2
MODE_NAMES = ("fixed", "roll", "slide")
MODE_COUNT = len(MODE_NAMES)
