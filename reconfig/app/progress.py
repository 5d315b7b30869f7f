"""``reconfig plan``'s progress on a terminal: A* expansions, segments, annealing blocks.

Drawn with tqdm on standard error; nothing is drawn when standard error is not a
terminal (tqdm's ``disable=None``) or when disabled, so logs and pipes stay clean.
"""

from __future__ import annotations

import sys

import numpy as np
from tqdm import tqdm


class TerminalProgress:
    """A :class:`reconfig.pipeline.Progress` that draws two bars: the search, then the
    segments with the current segment's annealing blocks and best energy."""

    def __init__(self, enabled: bool = True):
        self.enabled = enabled
        self._search = None
        self._segments = None
        self._label = ""

    def __enter__(self) -> TerminalProgress:
        return self

    def __exit__(self, *exc) -> None:
        for bar in (self._search, self._segments):
            if bar is not None:
                bar.close()

    def _bar(self, **kwargs):
        disable = None if self.enabled else True
        return tqdm(file=sys.stderr, disable=disable, dynamic_ncols=True, leave=True, **kwargs)

    def search(self, expansions: int) -> None:
        if self._search is None:
            self._search = self._bar(desc="A* search", unit=" expansions")
        self._search.update(expansions - self._search.n)

    def segment(
        self, index: int, total: int, start, target, depth: int, holding: int | None = None
    ) -> None:
        if self._search is not None:
            self._search.close()
            self._search = None
        if self._segments is None:
            self._segments = self._bar(desc="segments", total=total, unit=" seg")
        self._segments.total = max(total, self._segments.n)
        split = f" (half^{depth})" if depth else ""
        held = f", {holding} holding" if holding is not None else ""
        self._label = f"segment {index}/{total}{split} to {np.round(np.asarray(target), 3)}{held}"
        self._segments.set_description_str(self._label)
        self._segments.refresh()

    def block(self, block: int, blocks: int, best_energy: float) -> None:
        if self._segments is not None:
            self._segments.set_postfix_str(f"block {block}/{blocks}, best energy {best_energy:.3g}")

    def segment_done(self, result) -> None:
        if self._segments is None or not self.enabled:
            return
        if result.admissible:
            self._segments.update(1)
        else:
            self._segments.write(f"  {self._label}: not admissible ({result.reason})")
