"""Plan files (FORMATS.md "Plan: JSON"): strict reading and atomic writing.

A plan is kept as the plain JSON object of FORMATS.md (a ``dict``): the format is the
contract, so no second in-memory schema can drift from it. :func:`read_plan` rejects
anything FORMATS.md does not allow, one problem per line, each naming the key
(``steps[3].contacts[1].force``) and what is allowed. :func:`write_plan` writes through a
temporary file and a rename, so a reader never sees half a plan.

Extensions of FORMATS.md (new keys, never new meanings):

- ``scene_file``: the scene file the plan was made from, relative to the plan's folder
  when the plan sits beside it (``reconfig plan`` copies the scene there as
  ``scene.toml``), else absolute.
- per step, ``external_wrench`` is gravity plus the table's friction for the motion from
  this step to the next; the last step is at rest (gravity only).
- the last step's contacts have ``mode = "fixed"``: nothing moves after the goal.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from reconfig.errors import ReconfigError
from reconfig.io.atomic_files import atomic_write_text

FORMAT = "reconfig-plan/1"
STATUSES = ("solved", "failed")
MODES = ("fixed", "roll", "slide")
TOP_KEYS = (
    "format",
    "scene",
    "scene_sha256",
    "dimension",
    "status",
    "message",
    "seed",
    "subgoals",
    "steps",
    "stats",
)
OPTIONAL_TOP_KEYS = ("scene_file",)
STEP_KEYS = ("object_pose", "external_wrench", "contacts")
CONTACT_KEYS = ("agent", "mode", "point", "normal", "force")
OPTIONAL_CONTACT_KEYS = ("q", "friction_usage")
"""``q`` is left out for ``robot_tip`` agents (their robot's joints are the step's
``robots``); whether a contact needs one is the scene's to say (``reconfig verify``)."""
ROBOT_KEYS = ("name", "joints", "q")
# Lengths per dimension: pose, wrench, point / normal / force.
LENGTHS = {2: (3, 3, 2), 3: (7, 6, 3)}


def require_same_world(plan: Mapping, scene) -> None:
    """Raise :class:`ReconfigError` when ``plan`` is not of ``scene``'s dimension."""
    if plan.get("dimension") != scene.dimension:
        raise ReconfigError(
            f"got a dimension {plan.get('dimension')!r} plan for a dimension "
            f"{scene.dimension} scene; allowed: a plan of the scene's dimension"
        )


class PlanError(ReconfigError):
    """A plan file is unreadable or does not follow FORMATS.md."""

    def __init__(self, problems: list[str], source: str | None = None):
        self.problems = list(problems)
        head = f"invalid plan {source}" if source else "invalid plan"
        lines = [f"{head}: {len(self.problems)} problem(s)"] + [f"  - {p}" for p in problems]
        super().__init__("\n".join(lines))


def read_plan(path: str | os.PathLike[str]) -> dict:
    """The plan in ``path``, checked against FORMATS.md; :class:`PlanError` otherwise."""
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise PlanError(["file not found"], str(path)) from None
    except (OSError, UnicodeDecodeError) as error:
        raise PlanError([f"cannot read the file as UTF-8 text: {error}"], str(path)) from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as error:
        raise PlanError([f"not JSON: {error}"], str(path)) from None
    problems = plan_problems(data)
    if problems:
        raise PlanError(problems, str(path))
    return data


def write_plan(path: str | os.PathLike[str], plan: Mapping[str, Any]) -> None:
    """Write ``plan`` atomically after checking it (a writer bug is caught here, not by
    the user's checker)."""
    problems = plan_problems(plan)
    if problems:
        raise PlanError(problems, "(being written)")
    atomic_write_text(path, dumps(plan))


def dumps(plan: Mapping[str, Any]) -> str:
    """The plan's JSON text: one top-level key per line and one line per step and
    subgoal, floats as Python's shortest round-trip repr (the same plan gives the same
    bytes)."""

    def compact(value) -> str:
        return json.dumps(value, separators=(", ", ": "), allow_nan=False)

    lines = []
    for key, value in plan.items():
        if key in ("steps", "subgoals") and value:
            items = ",\n".join(f"  {compact(item)}" for item in value)
            lines.append(f" {json.dumps(key)}: [\n{items}\n ]")
        else:
            lines.append(f" {json.dumps(key)}: {compact(value)}")
    return "{\n" + ",\n".join(lines) + "\n}\n"


# ---------------------------------------------------------------------- validation


def plan_problems(data: Any) -> list[str]:
    """Every way ``data`` departs from FORMATS.md (empty when it follows it)."""
    problems: list[str] = []
    if not isinstance(data, Mapping):
        return [f"the plan must be a JSON object, got {type(data).__name__}"]
    _keys(data, "", TOP_KEYS, OPTIONAL_TOP_KEYS, problems)
    if data.get("format", FORMAT) != FORMAT:
        problems.append(f"format: must be {FORMAT!r}, got {data.get('format')!r}")
    for key in ("scene", "scene_sha256", "message"):
        if key in data and not isinstance(data[key], str):
            problems.append(f"{key}: must be a string")
    if "scene_file" in data and not isinstance(data["scene_file"], str):
        problems.append("scene_file: must be a string")
    dimension = data.get("dimension")
    if dimension not in LENGTHS or isinstance(dimension, bool):
        problems.append(f"dimension: must be 2 or 3, got {dimension!r}")
        return problems
    pose_n, wrench_n, vector_n = LENGTHS[dimension]
    if "status" in data and data["status"] not in STATUSES:
        problems.append(f"status: must be one of {', '.join(STATUSES)}, got {data['status']!r}")
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        problems.append(f"seed: must be an integer >= 0, got {seed!r}")
    if "stats" in data and not isinstance(data["stats"], Mapping):
        problems.append("stats: must be an object")
    subgoals = data.get("subgoals", [])
    if not isinstance(subgoals, list):
        problems.append("subgoals: must be a list of poses")
    else:
        for i, pose in enumerate(subgoals):
            _numbers(pose, f"subgoals[{i}]", pose_n, problems)
    steps = data.get("steps", [])
    if not isinstance(steps, list) or ("steps" in data and not steps):
        problems.append("steps: must be a non-empty list of steps")
        return problems
    for k, step in enumerate(steps):
        _step(step, f"steps[{k}]", (pose_n, wrench_n, vector_n), problems)
    return problems


def _keys(table, path, required, optional, problems) -> bool:
    allowed = ", ".join(required + optional)
    where = f"{path}." if path else ""
    for key in table:
        if key not in required and key not in optional:
            problems.append(f"{where}{key}: unknown key; allowed: {allowed}")
    missing = [k for k in required if k not in table]
    for key in missing:
        problems.append(f"{where}{key}: missing (required)")
    return not missing


def _numbers(value, path, length, problems) -> bool:
    ok = (
        isinstance(value, list)
        and len(value) == length
        and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
            for x in value
        )
    )
    if not ok:
        problems.append(f"{path}: must be a list of {length} finite numbers, got {value!r}")
    return ok


def _optional_number(table, key, path, problems) -> None:
    """An optional key holding a finite number or null (FORMATS.md, "Holding margin")."""
    value = table.get(key)
    if (
        key in table
        and value is not None
        and not (
            isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
        )
    ):
        problems.append(f"{path}.{key}: must be a finite number or null, got {value!r}")


def _step(step, path, lengths, problems) -> None:
    pose_n, wrench_n, vector_n = lengths
    if not isinstance(step, Mapping):
        problems.append(f"{path}: must be an object with keys {', '.join(STEP_KEYS)}")
        return
    _keys(step, path, STEP_KEYS, ("robots", "min_margin"), problems)
    _optional_number(step, "min_margin", path, problems)
    if "robots" in step:
        _robots(step["robots"], f"{path}.robots", problems)
    if "object_pose" in step:
        _numbers(step["object_pose"], f"{path}.object_pose", pose_n, problems)
    if "external_wrench" in step:
        _numbers(step["external_wrench"], f"{path}.external_wrench", wrench_n, problems)
    contacts = step.get("contacts", [])
    if not isinstance(contacts, list):
        problems.append(f"{path}.contacts: must be a list of contacts")
        return
    for i, contact in enumerate(contacts):
        where = f"{path}.contacts[{i}]"
        if not isinstance(contact, Mapping):
            problems.append(f"{where}: must be an object with keys {', '.join(CONTACT_KEYS)}")
            continue
        _keys(contact, where, CONTACT_KEYS, OPTIONAL_CONTACT_KEYS, problems)
        _optional_number(contact, "friction_usage", where, problems)
        if "agent" in contact and not isinstance(contact["agent"], str):
            problems.append(f"{where}.agent: must be a string (an agent's name)")
        if "mode" in contact and contact["mode"] not in MODES:
            allowed = ", ".join(MODES)
            problems.append(f"{where}.mode: must be one of {allowed}, got {contact['mode']!r}")
        if "q" in contact:
            q = contact["q"]
            if not isinstance(q, list) or not q:
                problems.append(f"{where}.q: must be a non-empty list of joint angles")
            else:
                _numbers(q, f"{where}.q", len(q), problems)
        for key in ("point", "normal", "force"):
            if key in contact:
                _numbers(contact[key], f"{where}.{key}", vector_n, problems)


def _robots(robots, path, problems) -> None:
    """A step's ``robots``: a list of ``{name, joints, q}``, as many joint names (strings)
    as finite values (FORMATS.md, "Robots from URDF")."""
    if not isinstance(robots, list):
        problems.append(f"{path}: must be a list of robots ({', '.join(ROBOT_KEYS)})")
        return
    for j, robot in enumerate(robots):
        where = f"{path}[{j}]"
        if not isinstance(robot, Mapping):
            problems.append(f"{where}: must be an object with keys {', '.join(ROBOT_KEYS)}")
            continue
        if not _keys(robot, where, ROBOT_KEYS, (), problems):
            continue
        if not isinstance(robot["name"], str):
            problems.append(f"{where}.name: must be a string (a robot's name)")
        joints = robot["joints"]
        if not isinstance(joints, list) or not all(isinstance(x, str) for x in joints):
            problems.append(f"{where}.joints: must be a list of joint names (strings)")
            continue
        _numbers(robot["q"], f"{where}.q", len(joints), problems)
