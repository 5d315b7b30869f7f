"""Sweep files: which plans a benchmark sweep runs (``reconfig sweep SWEEP.toml``).

A sweep is scenes x seeds x methods x setting variants; every combination is one run,
one ``reconfig plan`` with those settings. The file (TOML)::

    name = "sweep-small"
    scenes = ["disc-vertical.toml", "three-arms-ellipse.toml"]  # relative to this file
    seeds = [0, 1]            # a list of seeds, or a count N for seeds 0 .. N-1
    workers = 2               # optional: local worker processes (default: one per core)

    [settings]                # optional: overrides for every run, as in a scene's tables
    annealer.iterations = 200

    [grid]                    # optional: every combination of these values
    annealer.chains = [32, 128]

    [methods]                 # optional: named override sets (default: annealing = {})
    annealing = {}
    greedy = { annealer.method = "greedy" }

``[[variants]]`` (a list of override tables) may replace ``[grid]`` for settings that do
not form a grid. Everything is validated before any run starts: every override against
every scene, as ``reconfig plan --set`` would; ``annealer.seed`` comes from ``seeds``
only. A run's identity (:attr:`RunSpec.run_id`) hashes its scene's bytes, method,
settings and seed, so a sweep started again finds the runs it already finished.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import os
import re
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from reconfig.config.loading import load_scene, override_settings
from reconfig.config.scene import Scene
from reconfig.config.settings import SETTINGS_TABLES, show
from reconfig.errors import ReconfigError, SceneError

SWEEP_KEYS = ("name", "scenes", "seeds", "workers", "settings", "grid", "variants", "methods")
MAX_RUNS = 100_000
_SAFE = re.compile(r"[^A-Za-z0-9_.-]+")


class SweepError(ReconfigError):
    """A sweep file is unreadable or invalid; one message per problem, each naming the key."""

    def __init__(self, problems: list[str], source: str):
        self.problems = list(problems)
        lines = [f"invalid sweep {source}: {len(self.problems)} problem(s)"]
        lines += [f"  - {p}" for p in self.problems]
        super().__init__("\n".join(lines))


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: a plan of ``scene_path`` with ``settings`` and ``seed``."""

    scene_path: str
    """Absolute path of the scene file."""
    scene_name: str
    scene_sha256: str
    method: str
    settings: dict[str, Any]
    """Flat overrides ``"table.key" -> value`` (the sweep's, the grid point's and the
    method's), without ``annealer.seed``."""
    seed: int

    @property
    def overrides(self) -> dict[str, Any]:
        """Everything ``reconfig plan --set`` would get, seed included."""
        return {**self.settings, "annealer.seed": self.seed}

    @property
    def run_id(self) -> str:
        """``<scene>-<method>-seed<N>-<hash>``: readable, and unique per scene bytes,
        method, settings and seed."""
        key = json.dumps(
            [self.scene_sha256, self.method, sorted(self.settings.items()), self.seed],
            sort_keys=True,
            default=str,
        )
        digest = hashlib.sha256(key.encode()).hexdigest()[:10]
        return _SAFE.sub("_", f"{self.scene_name}-{self.method}-seed{self.seed}-{digest}")


@dataclass(frozen=True)
class Sweep:
    name: str
    source: str
    runs: tuple[RunSpec, ...]
    workers: int | None
    scenes: tuple[Scene, ...]


def load_sweep(path: str | os.PathLike[str]) -> Sweep:
    """Read and validate the sweep file ``path``; raises :class:`SweepError` listing every
    problem (or a :class:`SceneError` from a scene it names) before any run starts."""
    path = Path(path)
    source = str(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise SweepError([f"no such file; allowed: a sweep TOML file ({path})"], source) from None
    except IsADirectoryError:
        raise SweepError(["is a folder; allowed: a sweep TOML file"], source) from None
    except OSError as e:
        raise SweepError(
            [f"cannot read it ({e.strerror}); allowed: a readable file"], source
        ) from None
    except UnicodeDecodeError as e:
        raise SweepError(
            [f"byte {e.start} is not UTF-8; allowed: UTF-8 TOML text"], source
        ) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise SweepError([f"TOML syntax: {e}"], source) from None
    return parse_sweep(data, source, path.parent)


def parse_sweep(data: Mapping[str, Any], source: str, folder: Path) -> Sweep:
    """A sweep from its parsed TOML ``data``; scene paths are relative to ``folder``."""
    problems: list[str] = []
    unknown = sorted(set(data) - set(SWEEP_KEYS))
    problems += [f"{k}: unknown key; allowed: {', '.join(SWEEP_KEYS)}" for k in unknown]
    name = data.get("name", Path(source).stem)
    if not isinstance(name, str) or not name:
        problems.append(f"name: got {show(name)}; allowed: a non-empty string")
        name = Path(source).stem
    scene_paths = _scene_paths(data.get("scenes"), folder, problems)
    seeds = _seeds(data.get("seeds", 1), problems)
    workers = data.get("workers")
    if workers is not None and (type(workers) is not int or workers < 1):
        problems.append(f"workers: got {show(workers)}; allowed: an integer >= 1")
        workers = None
    fixed = _overrides(data.get("settings", {}), "settings", problems)
    variants = _variants(data, problems)
    methods = _methods(data.get("methods", {"annealing": {}}), problems)
    if problems:
        raise SweepError(problems, source)

    scenes = []
    for scene_path in scene_paths:
        try:
            scenes.append(load_scene(scene_path))
        except SceneError as error:
            problems += [f"scenes: {scene_path}: {p}" for p in error.problems]
    combos = [(m, v) for m in methods for v in variants]
    count = len(scenes) * len(combos) * len(seeds)
    if count > MAX_RUNS:
        problems.append(f"the sweep has {count} runs; allowed: at most {MAX_RUNS}")
    runs = []
    for scene in scenes if not problems else ():
        for (method, method_settings), (label, variant) in combos:
            settings = {**fixed, **variant, **method_settings}
            try:
                override_settings(scene, {**settings, "annealer.seed": 0})
            except SceneError as error:
                where = f"methods.{method}" + (f", {label}" if label else "")
                problems += [f"{scene.name}, {where}: {p}" for p in error.problems]
                continue
            for seed in seeds:
                runs.append(
                    RunSpec(
                        str(Path(scene.source).resolve()),
                        scene.name,
                        scene.sha256,
                        method,
                        settings,
                        seed,
                    )
                )
    if problems:
        raise SweepError(sorted(set(problems), key=problems.index), source)
    ids = [r.run_id for r in runs]
    if len(set(ids)) != len(ids):
        raise SweepError(["two runs are the same (scene, method, settings, seed)"], source)
    return Sweep(name, source, tuple(runs), workers, tuple(scenes))


def _scene_paths(value: Any, folder: Path, problems: list[str]) -> list[Path]:
    if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
        problems.append(
            f"scenes: got {show(value)}; allowed: a non-empty list of scene file paths "
            "(relative to the sweep file)"
        )
        return []
    paths = []
    for i, text in enumerate(value):
        path = (folder / text) if not Path(text).is_absolute() else Path(text)
        if not path.is_file():
            problems.append(f"scenes[{i}]: no such file {str(path)!r}; allowed: a scene file")
        elif path.resolve() in {p.resolve() for p in paths}:
            problems.append(f"scenes[{i}]: {text!r} is listed twice")
        else:
            paths.append(path)
    return paths


def _seeds(value: Any, problems: list[str]) -> list[int]:
    allowed = (
        "allowed: a count N >= 1 (seeds 0 .. N-1) or a list of distinct integers in [0, 2**32 - 1]"
    )
    if type(value) is int and 1 <= value <= MAX_RUNS:
        return list(range(value))
    good = (
        isinstance(value, list)
        and value
        and all(type(s) is int and 0 <= s < 2**32 for s in value)
        and len(set(value)) == len(value)
    )
    if not good:
        problems.append(f"seeds: got {show(value)}; {allowed}")
        return []
    return list(value)


def _overrides(value: Any, path: str, problems: list[str]) -> dict[str, Any]:
    """Nested ``{table: {key: value}}`` (dotted TOML keys parse the same; a quoted
    ``"table.key"`` works too) as flat ``"table.key" -> value``; values are validated
    later, against each scene."""
    if not isinstance(value, Mapping):
        problems.append(f"{path}: got {show(value)}; allowed: a table of settings tables")
        return {}
    flat = {}
    for table, keys in value.items():
        head, dot, rest = str(table).partition(".")
        if dot and head in SETTINGS_TABLES and rest:  # a quoted "table.key" = value
            table, keys = head, {rest: keys}
        if table not in SETTINGS_TABLES:
            problems.append(
                f"{path}.{table}: unknown settings table; allowed: {', '.join(SETTINGS_TABLES)}"
            )
        elif not isinstance(keys, Mapping):
            problems.append(f"{path}.{table}: got {show(keys)}; allowed: a table of settings")
        else:
            for key, v in keys.items():
                if (table, key) == ("annealer", "seed"):
                    problems.append(f"{path}.annealer.seed: set by the sweep's `seeds` only")
                else:
                    flat[f"{table}.{key}"] = v
    return flat


def _variants(data: Mapping[str, Any], problems: list[str]) -> list[tuple[str, dict]]:
    """(label, flat overrides) of every grid point, or of every ``[[variants]]`` entry."""
    if "grid" in data and "variants" in data:
        problems.append("grid, variants: give one of them, not both")
        return []
    if "variants" in data:
        value = data["variants"]
        if not isinstance(value, list) or not value:
            problems.append(f"variants: got {show(value)}; allowed: a non-empty array of tables")
            return []
        out = []
        for i, entry in enumerate(value):
            flat = _overrides(entry, f"variants[{i}]", problems)
            out.append((f"variants[{i}]", flat))
        return out
    grid = _overrides(data.get("grid", {}), "grid", problems)
    axes = []
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            problems.append(f"grid.{key}: got {show(values)}; allowed: a non-empty list of values")
            return []
        axes.append([(key, v) for v in values])
    points = []
    for point in itertools.product(*axes):
        label = ", ".join(f"{k}={v}" for k, v in point)
        points.append((f"grid point {label}" if label else "", dict(point)))
    return points


def _methods(value: Any, problems: list[str]) -> list[tuple[str, dict]]:
    if not isinstance(value, Mapping) or not value:
        problems.append(
            f"methods: got {show(value)}; allowed: a table of named override tables, "
            'e.g. methods.greedy = { annealer.method = "greedy" }'
        )
        return []
    out = []
    for name, table in value.items():
        if not _SAFE.sub("", name) == name or not name:
            problems.append(f"methods.{name}: allowed names: letters, digits, '_', '-', '.'")
            continue
        out.append((name, _overrides(table, f"methods.{name}", problems)))
    return out
