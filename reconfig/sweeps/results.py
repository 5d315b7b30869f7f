"""A sweep's ``results.jsonl``: one JSON object per finished run, appended, never rewritten.

Each record is written as one ``write`` of one line, flushed and fsynced before the
sweep goes on, so a sweep killed at any moment loses at most the line it was writing.
Reading skips a last line cut short by such a kill (and :class:`ResultsFile` cuts it
off, so the next record starts on a line of its own); a run recorded twice (retried)
counts by its last record.
"""

from __future__ import annotations

import fcntl
import json
import math
import os
from pathlib import Path
from typing import Any

from reconfig.errors import ReconfigError

RESULTS = "results.jsonl"


class ResultsFile:
    """Appends records to ``folder/results.jsonl``, holding an exclusive lock on it (one
    sweep per folder at a time). ``cut`` tells whether a partial last line was cut off."""

    def __init__(self, folder: str | os.PathLike[str]):
        self.path = Path(folder) / RESULTS
        self._handle = open(self.path, "ab")
        try:
            fcntl.flock(self._handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self._handle.close()
            raise ReconfigError(
                f"{self.path} is in use by another running sweep; allowed: one sweep per "
                "output folder at a time"
            ) from None
        self.cut = _cut_partial_line(self.path)

    def append(self, record: dict[str, Any]) -> None:
        line = json.dumps(_json_safe(record), sort_keys=True, allow_nan=False) + "\n"
        self._handle.write(line.encode("utf-8"))
        self._handle.flush()
        os.fsync(self._handle.fileno())

    def close(self) -> None:
        self._handle.close()

    def __enter__(self) -> ResultsFile:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _cut_partial_line(path: Path) -> bool:
    """Cut off a last line without its newline (a write that a kill cut short)."""
    data = path.read_bytes()
    if not data or data.endswith(b"\n"):
        return False
    with open(path, "r+b") as handle:
        handle.truncate(data.rfind(b"\n") + 1)
    return True


def read_results(folder: str | os.PathLike[str]) -> tuple[dict[str, dict], list[str]]:
    """(run id -> its last record, warnings) from ``folder/results.jsonl`` (empty when
    the file is missing). Lines that are not a JSON record with a ``run`` key are skipped
    with a warning naming the line."""
    path = Path(folder) / RESULTS
    records: dict[str, dict] = {}
    warnings: list[str] = []
    if not path.exists():
        return records, warnings
    data = path.read_bytes()
    lines = data.split(b"\n")
    if lines and lines[-1] == b"":
        lines.pop()
    elif lines:
        lines.pop()
        warnings.append(f"{path}: skipped its last line, cut short (a killed sweep)")
    for number, line in enumerate(lines, start=1):
        try:
            record = json.loads(line.decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError):
            warnings.append(f"{path}:{number}: not a JSON line; skipped")
            continue
        if not isinstance(record, dict) or not isinstance(record.get("run"), str):
            warnings.append(f"{path}:{number}: not a run record (no 'run' key); skipped")
            continue
        records[record["run"]] = record
    return records, warnings


def _json_safe(value: Any) -> Any:
    """JSON has no NaN or infinity: they become None."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    return value
