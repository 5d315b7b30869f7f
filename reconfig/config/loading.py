"""Loading a scene: read a scene TOML file (FORMATS.md), hash it, validate it into a
:class:`~reconfig.config.scene.Scene`, and apply setting overrides.

The top-level table is read here; the world tables (``[object]``, ``[environment]``,
``[[agents]]``) by the reader of the scene's world (:func:`reconfig.world.scene_reader`).
Validation collects every problem before failing with one
:class:`~reconfig.errors.SceneError`; each message names the key as a dotted path and
says what is allowed.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from reconfig.config.scene import SCENE_KEYS, Scene
from reconfig.config.settings import (
    SETTINGS_TABLES,
    Problems,
    Text,
    apply_overrides,
    read_key,
    read_settings,
    read_table,
    show,
)
from reconfig.errors import SceneError
from reconfig.world import DIMENSIONS, scene_reader


def load_scene(path: str | os.PathLike[str]) -> Scene:
    """Read, hash (SHA-256 of the bytes), decode (UTF-8) and validate a scene file."""
    source = os.fspath(path)
    try:
        data = Path(source).read_bytes()
    except FileNotFoundError:
        raise SceneError(
            [f"{source}: file not found; allowed: the path of an existing scene file (TOML)"],
            source,
        ) from None
    except OSError as e:
        raise SceneError(
            [
                f"{source}: cannot read the file ({e.strerror or e}); allowed: a readable "
                "regular file"
            ],
            source,
        ) from e
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise SceneError(
            [f"{source}: not valid UTF-8 (byte {e.start}: {e.reason}); allowed: a UTF-8 text file"],
            source,
        ) from None
    return _parse_text(text, source, hashlib.sha256(data).hexdigest())


def parse_scene_text(text: str, source: str | None = None) -> Scene:
    """Parse and validate scene TOML text; ``sha256`` is that of the text's UTF-8 bytes."""
    if not isinstance(text, str):
        raise SceneError([f"got {show(text)}; allowed: TOML text (a str)"], source)
    digest = hashlib.sha256(text.encode("utf-8", "surrogatepass")).hexdigest()
    return _parse_text(text, source, digest)


def _parse_text(text: str, source: str | None, sha256: str) -> Scene:
    where = source or "scene text"
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise SceneError(
            [f"{where}: TOML syntax error: {e}; allowed: TOML 1.0 (https://toml.io)"], source
        ) from None
    except RecursionError:
        raise SceneError(
            [f"{where}: TOML nested too deeply to read; allowed: a scene as in FORMATS.md"],
            source,
        ) from None
    return parse_scene(data, source, sha256)


def parse_scene(data: Mapping[str, Any], source: str | None = None, sha256: str = "") -> Scene:
    """Validate a scene given as a dict (parsed TOML). Raises :class:`SceneError` with
    every problem found."""
    problems = Problems()
    scene = _read_scene(data, problems, source, sha256)
    if problems or scene is None:
        raise SceneError(problems.messages or ["scene: invalid"], source)
    return scene


def override_settings(scene: Scene, overrides: Mapping[str, Any]) -> Scene:
    """``scene`` with settings replaced: ``overrides`` maps ``"planner.position_step"``
    style keys to values (see :func:`reconfig.config.settings.parse_override`). Every override is
    validated like the scene's own tables; bad ones raise :class:`SceneError`."""
    by_table: dict[str, dict[str, Any]] = {}
    unknown = []
    for dotted, value in overrides.items():
        table, _, key = str(dotted).partition(".")
        if table not in SETTINGS_TABLES or not key:
            unknown.append(
                f"{dotted}: unknown setting; allowed: TABLE.KEY with TABLE one of "
                + ", ".join(SETTINGS_TABLES)
            )
        else:
            by_table.setdefault(table, {})[key] = value
    if unknown:
        raise SceneError(unknown, "(command-line overrides)")
    changes = {
        table: apply_overrides(getattr(scene, table), values, table)
        for table, values in by_table.items()
    }
    return dataclasses.replace(scene, **changes)


def _read_scene(data: Any, problems: Problems, source: str | None, sha256: str) -> Scene | None:
    top = read_table(data, "", problems, SCENE_KEYS)
    if top is None:
        return None
    name = read_key(top, "name", "", Text(), problems)
    dimension = _read_dimension(top, problems)
    base_dir = Path(source).parent if source else None
    parts = {"object": None, "environment": None, "agents": None}
    if dimension in DIMENSIONS:
        parts = scene_reader(dimension)(top, problems, base_dir)
        if "robots" in top and "robots" not in parts:  # this world reads no robots
            problems.add(
                "robots",
                "only spatial scenes (dimension = 3) load robots; allowed: [[robots]] in a "
                "scene with dimension = 3",
            )
    settings = {
        table: read_settings(cls, top.get(table), table, problems)
        for table, cls in SETTINGS_TABLES.items()
    }
    if problems:
        return None
    return Scene(
        name=name,
        dimension=dimension,
        object=parts["object"],
        environment=parts["environment"],
        agents=parts["agents"],
        robots=parts.get("robots") or (),
        source=source,
        sha256=sha256,
        base_dir=base_dir,
        **settings,
    )


def _read_dimension(top: Mapping[str, Any], problems: Problems) -> int | None:
    """``dimension``: 2 (planar) or 3 (spatial)."""
    allowed = "2 (planar) or 3 (spatial)"
    if "dimension" not in top:
        problems.add("dimension", f"missing required key; allowed: {allowed}")
        return None
    value = top["dimension"]
    is_int = isinstance(value, int) and not isinstance(value, bool)
    if not is_int or value not in DIMENSIONS:
        problems.add("dimension", f"got {show(value)}; allowed: {allowed}")
        return None
    return value
