"""The terminal progress: a failed segment's line names its halving and, where the scene
asks for a holding preference, the holding count it was tried at."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from reconfig.app import progress as progress_module
from reconfig.app.progress import TerminalProgress


def test_a_failed_attempt_line_names_its_halving_and_holding_count(monkeypatch):
    lines = []
    monkeypatch.setattr(progress_module.tqdm, "write", lambda self, s, **kw: lines.append(s))
    failed = SimpleNamespace(admissible=False, reason="step 2: a collision")
    with TerminalProgress(enabled=True) as shown:
        shown.segment(2, 5, None, np.array([0.1, 0.2, 0.3]), 1, 3)
        shown.segment_done(failed)
        shown.segment(2, 5, None, np.array([0.1, 0.2, 0.3]), 1)
        shown.segment_done(failed)
    assert lines == [
        "  segment 2/5 (half^1) to [0.1 0.2 0.3], 3 holding: not admissible (step 2: a collision)",
        "  segment 2/5 (half^1) to [0.1 0.2 0.3]: not admissible (step 2: a collision)",
    ]
