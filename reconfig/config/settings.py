"""Tunable settings (the optional ``[planner]``, ``[annealer]`` and ``[forces]`` tables).

Each settings class is a frozen dataclass whose fields carry a default and a *check*
(``field(metadata={"check": ...})``): the same check validates a scene table and a
command-line override, so both reject the same values with the same message.

The first half of this module holds the small typed readers that every scene table is
validated with (:mod:`reconfig.config.scene` reuses them): they never raise; they append one
message per problem to a :class:`Problems` list, each message starting with the key's
dotted path (``agents[1].links``) and ending with ``allowed: ...``.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import re
import reprlib
import sys
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any, TypeVar

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from reconfig.errors import SceneError

__all__ = [
    "AnnealerSettings",
    "ForceSettings",
    "PlannerSettings",
    "apply_overrides",
    "parse_override",
    "read_settings",
]

# --------------------------------------------------------------------------------------
# Key paths and problem messages
# --------------------------------------------------------------------------------------

_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")
_repr = reprlib.Repr()
_repr.maxstring = 40
_repr.maxother = 40
_repr.maxlist = _repr.maxtuple = _repr.maxdict = 6
_repr.maxlevel = 3


def key_path(parent: str, key: object) -> str:
    """``parent.key`` (just ``key`` at the top level); odd keys are quoted as in TOML."""
    text = key if isinstance(key, str) and _BARE_KEY.fullmatch(key) else _repr.repr(key)
    return f"{parent}.{text}" if parent else str(text)


def index_path(parent: str, index: int) -> str:
    """``parent[index]``: an element of an array."""
    return f"{parent}[{index}]"


def show(value: object) -> str:
    """A short description of a bad value for a message: its repr and TOML type."""
    return f"{_repr.repr(value)} ({type_name(value)})"


def type_name(value: object) -> str:
    """The TOML name of a value's type, with an article."""
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, numbers.Integral):
        return "an integer"
    if isinstance(value, numbers.Real):
        return "a float"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, Mapping):
        return "a table"
    if isinstance(value, (list, tuple)):
        return "an array"
    return f"a {type(value).__name__}"


class Problems:
    """Collects problem messages; each one is ``"<key path>: <what is wrong>; allowed: ..."``."""

    def __init__(self) -> None:
        self.messages: list[str] = []

    def add(self, path: str, message: str) -> None:
        self.messages.append(f"{path}: {message}" if path else message)

    def __len__(self) -> int:
        return len(self.messages)

    def __bool__(self) -> bool:
        return bool(self.messages)


def _is_number(value: object) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _is_array(value: object) -> bool:
    return isinstance(value, (list, tuple))


# --------------------------------------------------------------------------------------
# Checks: each one validates one value and describes what it allows
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Number:
    """A finite real number (an integer is fine, a boolean is not), optionally bounded."""

    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    unit: str = ""

    def describe(self) -> str:
        bounds = []
        if self.gt is not None:
            bounds.append(f"> {self.gt:g}")
        if self.ge is not None:
            bounds.append(f">= {self.ge:g}")
        if self.lt is not None:
            bounds.append(f"< {self.lt:g}")
        if self.le is not None:
            bounds.append(f"<= {self.le:g}")
        text = "a finite number" + (" " + " and ".join(bounds) if bounds else "")
        return text + (f" ({self.unit})" if self.unit else "")

    def read(self, value: Any, path: str, problems: Problems) -> float | None:
        if not _is_number(value):
            problems.add(path, f"got {show(value)}; allowed: {self.describe()}")
            return None
        try:
            number = float(value)
        except (OverflowError, ValueError, TypeError):
            number = math.inf
        if not math.isfinite(number):
            problems.add(path, f"got {_repr.repr(value)}, not finite; allowed: {self.describe()}")
            return None
        if (
            (self.gt is not None and not number > self.gt)
            or (self.ge is not None and not number >= self.ge)
            or (self.lt is not None and not number < self.lt)
            or (self.le is not None and not number <= self.le)
        ):
            problems.add(path, f"got {number:g}; allowed: {self.describe()}")
            return None
        return number


@dataclass(frozen=True)
class Integer:
    """An integer (not a float such as ``5.0``, not a boolean) within bounds."""

    ge: int | None = None
    le: int = 2**63 - 1
    """Upper bound; the default keeps every integer representable as an int64."""

    def describe(self) -> str:
        bounds = [f">= {self.ge}"] if self.ge is not None else []
        bounds += [f"<= {self.le}"] if self.le != 2**63 - 1 else []
        return " ".join(["an integer", " and ".join(bounds)]).strip()

    def read(self, value: Any, path: str, problems: Problems) -> int | None:
        if not isinstance(value, numbers.Integral) or isinstance(value, bool):
            problems.add(path, f"got {show(value)}; allowed: {self.describe()}")
            return None
        number = int(value)
        if (self.ge is not None and number < self.ge) or number > self.le:
            hidden = number > self.le == 2**63 - 1  # the default bound is not described
            allowed = self.describe() + (f" and <= {self.le}" if hidden else "")
            problems.add(path, f"got {_repr.repr(number)}; allowed: {allowed}")
            return None
        return number


@dataclass(frozen=True)
class Boolean:
    """``true`` or ``false``."""

    def describe(self) -> str:
        return "a boolean (true or false)"

    def read(self, value: Any, path: str, problems: Problems) -> bool | None:
        if not isinstance(value, bool):
            problems.add(path, f"got {show(value)}; allowed: {self.describe()}")
            return None
        return value


@dataclass(frozen=True)
class Text:
    """A non-empty string, optionally one of fixed ``choices``."""

    choices: tuple[str, ...] = ()

    def describe(self) -> str:
        if self.choices:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        return "a non-empty string"

    def read(self, value: Any, path: str, problems: Problems) -> str | None:
        if not isinstance(value, str) or not value or (self.choices and value not in self.choices):
            problems.add(path, f"got {show(value)}; allowed: {self.describe()}")
            return None
        return value


@dataclass(frozen=True)
class Numbers:
    """An array of numbers, each checked by ``each``: exactly ``length`` of them, or
    (``length=None``) at least one. ``what`` names the components, e.g. ``(x, y, theta)``.
    """

    length: int | None
    each: Number = Number()
    what: str = ""

    def describe(self) -> str:
        count = f"{self.length}" if self.length is not None else "a non-empty list of"
        article = "a list of " if self.length is not None else ""
        what = f" {self.what}" if self.what else ""
        return f"{article}{count} numbers{what}, each {self.each.describe()}"

    def read(self, value: Any, path: str, problems: Problems) -> tuple[float, ...] | None:
        if not _is_array(value):
            problems.add(path, f"got {show(value)}; allowed: {self.describe()}")
            return None
        if (self.length is None and not value) or (
            self.length is not None and len(value) != self.length
        ):
            problems.add(path, f"got {len(value)} numbers; allowed: {self.describe()}")
            return None
        before = len(problems)
        items = [self.each.read(v, index_path(path, i), problems) for i, v in enumerate(value)]
        return None if len(problems) > before else tuple(items)  # type: ignore[arg-type]


@dataclass(frozen=True)
class SettingOverrides:
    """A table of overrides of some of one settings class's fields (``allowed``), each
    checked by that field's own check; read as a sorted tuple of ``(name, value)`` pairs
    (hashable, so the settings stay frozen). ``of`` names the class in
    :data:`SETTINGS_TABLES`, looked up when a table is read."""

    of: str
    allowed: tuple[str, ...]

    def describe(self) -> str:
        return "a table of [" + self.of + "] settings among " + ", ".join(self.allowed)

    def read(self, value: Any, path: str, problems: Problems) -> tuple | None:
        if not isinstance(value, Mapping):
            problems.add(path, f"got {show(value)}; allowed: {self.describe()}")
            return None
        before = len(problems)
        read_table(value, path, problems, self.allowed)
        checks = {f.name: f.metadata["check"] for f in dataclasses.fields(SETTINGS_TABLES[self.of])}
        pairs = []
        for name in sorted(value):
            if name in self.allowed:
                checked = checks[name].read(value[name], key_path(path, name), problems)
                pairs.append((name, checked))
        return None if len(problems) > before else tuple(pairs)


REQUIRED: Any = object()
"""Marker for :func:`read_key`: the key must be present."""


def read_key(
    table: Mapping[str, Any],
    key: str,
    path: str,
    check: Any,
    problems: Problems,
    default: Any = REQUIRED,
) -> Any:
    """Read ``table[key]`` with ``check``; report a missing required key. Returns the
    checked value, ``default`` when the key is absent, or ``None`` on a problem."""
    child = key_path(path, key)
    if key not in table:
        if default is REQUIRED:
            problems.add(child, f"missing required key; allowed: {check.describe()}")
            return None
        return default
    return check.read(table[key], child, problems)


def read_table(
    value: Any, path: str, problems: Problems, allowed: Iterable[str], where: str = ""
) -> Mapping[str, Any] | None:
    """Check that ``value`` is a table whose keys are all in ``allowed``; report each
    unknown key with the allowed ones. Returns the table (``None`` if not a table)."""
    allowed = sorted(allowed)
    listing = ", ".join(allowed) if allowed else "(none)"
    name = where or (f"[{path}]" if path else "the top level")
    if not isinstance(value, Mapping):
        problems.add(path or "scene", f"got {show(value)}; allowed: a table with keys {listing}")
        return None
    for key in value:
        if key not in allowed:
            problems.add(key_path(path, key), f"unknown key; allowed keys in {name}: {listing}")
    return value


def read_array_of_tables(value: Any, path: str, problems: Problems) -> list[Mapping] | None:
    """Check that ``value`` is an array of tables (``[[path]]``); returns it or ``None``."""
    if not _is_array(value) or not all(isinstance(v, Mapping) for v in value):
        problems.add(path, f"got {show(value)}; allowed: an array of tables ([[{path}]])")
        return None
    return list(value)


def read_named_tables(value: Any, path: str, problems: Problems, read_one) -> tuple | None:
    """An array of at least one table (``[[agents]]``), each read by ``read_one(table,
    item_path, problems)``, whose ``name`` keys are unique; ``None`` on any problem."""
    before = len(problems)
    items = read_array_of_tables(value, path, problems)
    if items is None:
        return None
    if not items:
        problems.add(path, f"got no entries; allowed: at least one [[{path}]] table")
    read = [read_one(item, index_path(path, i), problems) for i, item in enumerate(items)]
    first_index: dict[str, int] = {}
    for i, item in enumerate(items):
        name = item.get("name")
        if isinstance(name, str) and name in first_index:
            problems.add(
                key_path(index_path(path, i), "name"),
                f"duplicate name {name!r} (also {path}[{first_index[name]}].name); "
                f"allowed: a name unique among the {path}",
            )
        elif isinstance(name, str):
            first_index[name] = i
    return None if len(problems) > before else tuple(read)


# --------------------------------------------------------------------------------------
# Settings
# --------------------------------------------------------------------------------------


def _setting(default: Any, check: Any) -> Any:
    return field(default=default, metadata={"check": check})


@dataclass(frozen=True)
class PlannerSettings:
    """The global planner: A* over object poses, and the step size of plans."""

    position_step: float = _setting(0.01, Number(gt=0, unit="m"))
    """m. A* lattice step in x and y; > 0. Default 0.01."""
    angle_step: float = _setting(math.pi / 16, Number(gt=0, unit="rad"))
    """rad. A* lattice step in theta; > 0. Default pi/16 = 0.19634954084936207."""
    rotation_weight: float = _setting(0.05, Number(ge=0, unit="m/rad"))
    """m/rad. Edge cost of one radian of rotation, next to metres of translation; >= 0.
    Default 0.05."""
    clearance: float = _setting(0.005, Number(ge=0, unit="m"))
    """m. Smallest object-obstacle distance along the path; >= 0. Default 0.005."""
    max_expansions: int = _setting(50000, Integer(ge=1))
    """Count. A* gives up after this many node expansions; integer > 0. Default 50000."""
    max_replans: int = _setting(5, Integer(ge=0))
    """Count. Global replans allowed after a segment fails locally; integer >= 0.
    Default 5."""
    max_step_translation: float = _setting(0.005, Number(gt=0, unit="m"))
    """m. Largest object translation between consecutive plan steps; > 0. Default 0.005."""
    max_step_rotation: float = _setting(0.05, Number(gt=0, unit="rad"))
    """rad. Largest object rotation between consecutive plan steps; > 0. Default 0.05."""
    max_joint_step: float = _setting(0.5, Number(gt=0, unit="rad"))
    """rad. Largest change of any joint angle between consecutive plan steps (more would
    be a jump, such as an elbow flipping, not a motion); > 0. Default 0.5."""
    min_holding_contacts: int = _setting(2, Integer(ge=0))
    """Count. Contacts that must hold (fixed or rolling) in every step of a motion, at
    most every contact; the others may slide. With fewer than two, nothing but an exact
    balance of forces stops the object turning about the one that holds, and a physics
    engine's replay loses it there (README "Model and assumptions"); integer >= 0, and 0
    allows any modes. Default 2."""
    preferred_holding_contacts: int = _setting(0, Integer(ge=0))
    """Count. Contacts the local planner first asks to hold in every step of a segment
    (at most every contact); a segment that fails so is tried again at
    ``min_holding_contacts`` before it is halved. A fingertip, force-controlled along
    its normal, pins only the object's motion across the normal: in the plane three
    holding contacts pin all three of the object's motions, and with one sliding the
    third is left to an exact balance of forces, along which an open-loop replay
    drifts (README "Planning a scene"). 0 or at most ``min_holding_contacts``: no
    preference. Integer >= 0. Default 0."""
    max_prismatic_step: float = _setting(0.05, Number(gt=0, unit="m"))
    """m. Largest change of any prismatic joint (robots from URDF) between consecutive
    plan steps, as ``max_joint_step`` bounds revolute joints in radians; > 0.
    Default 0.05."""


RETRY_KEYS = (
    "initial_temperature",
    "final_temperature_ratio",
    "temperature_quantile",
    "cold_share",
    "cold_factor",
    "proposal_shrink",
    "final_descent",
    "restart_stalled",
    "violation_weight",
    "mode_flip_probability",
    "proposal_scale",
    "target_acceptance",
    "stop_energy",
    "patience_blocks",
    "parallel_tempering",
    "tempering_ladder",
    "method",
)
"""The ``[annealer]`` settings its ``retry`` table may change: not ``chains``,
``block_iterations`` or ``steps_per_segment`` (each a compiled shape: a retry would
compile again), not ``iterations`` (a halved segment's retries double it) nor ``seed``
(every attempt has its own)."""

DEFAULT_RETRY = (("cold_share", 0.0), ("restart_stalled", False))


@dataclass(frozen=True)
class AnnealerSettings:
    """The local planner: simulated annealing over relative velocity matrices."""

    chains: int = _setting(128, Integer(ge=1))
    """Count. Annealing chains run in parallel (one vmapped batch); integer > 0.
    Default 128."""
    iterations: int = _setting(400, Integer(ge=1))
    """Count. Most annealing iterations per segment (it may stop earlier, see
    ``stop_energy`` and ``patience_blocks``); integer > 0. Default 400."""
    block_iterations: int = _setting(50, Integer(ge=1))
    """Count. Iterations run per compiled block between host checks; integer > 0.
    Default 50."""
    steps_per_segment: int = _setting(8, Integer(ge=1))
    """Count. Plan steps each candidate motion is evaluated on, per subgoal segment;
    integer > 0. Default 8."""
    initial_temperature: float = _setting(0.0, Number(ge=0, unit="energy units"))
    """Energy units. Starting temperature; >= 0, and 0 chooses it automatically from the
    initial energies. Default 0.0."""
    final_temperature_ratio: float = _setting(1e-5, Number(gt=0, le=1))
    """Dimensionless. Final temperature / initial temperature; in (0, 1]. The chains end
    below an admissible motion's energy (0.01-1) from a ``T_0`` of about 1e3; 1e-3 left
    them near T = 1 (its "warmer end" variant in ``experiments/09_schedule_ablation``;
    the committed run has it only with shrinking proposals, "earlier default").
    Default 1e-5."""
    temperature_quantile: float = _setting(0.5, Number(gt=0, le=1))
    """Dimensionless. The automatic ``T_0`` accepts, with probability 0.8, an uphill
    energy rise of this quantile of a calibration block's uphill rises; in (0, 1]. Most
    uphill proposals break a hard constraint (rises of about 1e3), so 0.5 (the median)
    starts hot enough to leave a hard violation behind, and a low quantile (0.1) starts
    on the soft terms' scale, like greedy descent (tried by hand: more segments solved,
    but at 0.25 with ratio 1e-4 the obstacle example's whole plan failed at its seed).
    Default 0.5."""
    cold_share: float = _setting(1.0, Number(ge=0, le=1))
    """Fraction of the chains that run the schedule ``cold_factor`` times colder, spread
    evenly over them (plain annealing; parallel tempering's ladder sets every chain's
    temperature instead); in [0, 1]. Cold chains finish descents the way greedy descent
    does, hot ones leave hard-constraint violations behind. The calibrated ``T_0`` is set
    by hard-constraint jumps (about 1e3), so at 1 every chain anneals on the soft terms'
    scale, from 0.01 of it: with the restarts and the violation step that solved every
    seed of the three-arm and polygon segments of two sets of experiment 02's segments
    and of the disc's, and 2 of 20 of the obstacle one (greedy descent 0;
    ``experiments/09_schedule_ablation``, results in ``defaults/`` and
    ``defaults-later-segments/``). ``retry`` runs hot chains (0). Default 1.0."""
    cold_factor: float = _setting(0.01, Number(gt=0, le=1))
    """Dimensionless. The cold chains' temperature over the schedule's (see
    ``cold_share``); in (0, 1]. Default 0.01."""
    proposal_shrink: float = _setting(0.0, Number(ge=0))
    """Dimensionless. Proposal scales follow ``(T / T_0) ** proposal_shrink`` (at least
    5% of ``proposal_scale``); >= 0. 0 keeps every proposal at ``proposal_scale``: with
    the earlier 0.5 the cold end of the schedule took steps too small to finish a
    descent (``experiments/09_schedule_ablation``). Default 0.0."""
    final_descent: float = _setting(0.0, Number(ge=0, lt=1))
    """Fraction of the iterations, rounded to whole blocks at the end of the schedule (and
    never the first block), run at ``T = 0`` after every chain goes back to its own best
    candidate, a chain whose best stalls over one of its blocks restarting from the
    population's best: a greedy descent that finishes what the annealing found (``method =
    "annealing"``, with or without parallel tempering; the baselines run without it); in
    [0, 1). Default 0.0."""
    restart_stalled: bool = _setting(True, Boolean())
    """Boolean. Before each block, a chain whose best energy fell by less than 1% over the
    last block restarts from the population's best candidate (``method = "annealing"``,
    with or without parallel tempering; the baselines run without it). It exploits what
    the population found: more segments solved at the first attempt, fewer where the
    search must leave a violation behind, so ``retry`` turns it off
    (``experiments/09_schedule_ablation``). Default true."""
    violation_weight: float = _setting(10.0, Number(ge=0, unit="energy units"))
    """Energy units. Added to a candidate's energy per hard part (reach, joint limits and
    steps, penetration, contact band, force) whose residual exceeds its tolerance
    (``kernels.energy_weights.VIOLATION_TOLERANCES``): a step that keeps a candidate
    breaking a rule by a hair (a 25 um penetration costs 0.025 in the hard term) from
    ranking below an admissible one with larger soft costs; >= 0, and 0 leaves the
    weighted residuals alone. With the restarts it solved all 20 seeds of a three-arm
    segment of experiment 02 (16 without it) and 2 of the obstacle segment's (3 without
    it), and 18 of a polygon segment's (20 without it); with the cold chains as well
    (``cold_share`` 1, the default) every seed of both polygon segments
    (``experiments/09_schedule_ablation``, results in ``defaults/`` and
    ``defaults-later-segments/``). Default 10.0."""
    target_acceptance: float = _setting(0.0, Number(ge=0, lt=1))
    """Fraction of proposals each block should accept: after every block the proposal
    scales' factor is multiplied by ``exp(2 (acceptance - target))`` (within 0.05-20;
    ``reconfig.annealing.ProposalAdaptation``), so steps grow where most are accepted
    and shrink where few are (``method = "annealing"`` only); in [0, 1), and 0 keeps the
    scales as the schedule sets them. Default 0.0."""
    mode_flip_probability: float = _setting(0.05, Number(ge=0, le=1))
    """Probability per proposal of changing one contact's mode; in [0, 1]. Default 0.05."""
    proposal_scale: float = _setting(0.005, Number(gt=0, unit="m"))
    """m. Scale of the random proposal steps (shrinking with the temperature only when
    ``proposal_shrink`` > 0); > 0.
    Default 0.005."""
    stop_energy: float = _setting(0.01, Number(ge=0, unit="energy units"))
    """Energy units. A segment's annealing stops after the block in which its best energy
    falls to this or below (nothing left worth searching for); >= 0, and 0 never stops
    early. Default 0.01."""
    patience_blocks: int = _setting(2, Integer(ge=0))
    """Count. A segment's annealing stops when its best energy has improved by less than
    1% over this many blocks and the best candidate is admissible; integer >= 0, and 0
    runs every iteration. Default 2."""
    parallel_tempering: bool = _setting(False, Boolean())
    """Boolean. Run the chains at a ladder of temperatures with replica exchange instead
    of one schedule (``method = "annealing"`` only). Default false."""
    tempering_ladder: str = _setting("geometric", Text(choices=("geometric", "swap_rates")))
    """Where parallel tempering's 8 rungs sit between 1 and ``1 / final_temperature_ratio``
    times the schedule's temperature: ``"geometric"`` (fixed, equal ratios) or
    ``"swap_rates"`` (moved after every exchange toward equal swap rates between
    neighbouring rungs: ``reconfig.annealing.LadderAdaptation``). Default "geometric"."""
    method: str = _setting("annealing", Text(choices=("annealing", "greedy", "random")))
    """How each segment's candidates are searched, on the same budget of ``chains x
    iterations`` energy evaluations: ``"annealing"`` (the schedule above), ``"greedy"``
    (Metropolis at ``T = 0`` from the same start: descent only) or ``"random"`` (the best
    of ``chains x iterations`` independent random candidates, the prior art's random
    selection; it runs every draw, no early stop). Default "annealing"."""
    seed: int = _setting(0, Integer(ge=0, le=2**32 - 1))
    """Integer in [0, 2**32 - 1]. Seed of the random number generator. Default 0."""
    retry: tuple = _setting(DEFAULT_RETRY, SettingOverrides("annealer", RETRY_KEYS))
    """Table of the settings above that a segment's retries use instead (the fallback
    holding count, then the halves: ``reconfig.pipeline``); its keys are among
    ``RETRY_KEYS`` (the schedule, not the compiled shapes or the seed), and the other
    settings stay as they are. The table is one setting: one given in a scene, a sweep or
    ``--set annealer.retry.KEY=VALUE`` replaces the default as a whole, so it names every
    setting the retries change, and an empty table ``{}`` retries with the first
    attempt's settings. Default ``{ cold_share = 0.0, restart_stalled = false }``: the
    first attempt exploits (cold chains restarting from the population's best), a retry
    explores (independent hot chains)."""

    def for_retry(self) -> AnnealerSettings:
        """These settings as a segment's retries use them (``retry`` applied)."""
        return dataclasses.replace(self, **dict(self.retry))

    def _relation_problems(self) -> list[tuple[str, str]]:
        for settings, name in ((self, "parallel_tempering"), (self.for_retry(), "retry")):
            if settings.parallel_tempering and settings.method != "annealing":
                return [
                    (
                        name,
                        f"parallel_tempering true with method {settings.method!r}; allowed: "
                        'true only with method "annealing"',
                    )
                ]
        return []


@dataclass(frozen=True)
class ForceSettings:
    """Force refinement: the host QP that replaces the annealer's forces."""

    min_normal_force: float = _setting(0.1, Number(gt=0, unit="N"))
    """N. Smallest normal force at an active contact; > 0. Default 0.1."""
    max_normal_force: float = _setting(50.0, Number(gt=0, unit="N"))
    """N. Largest normal force at a contact; > min_normal_force. Default 50.0."""
    target_margin: float = _setting(0.3, Number(ge=0, lt=1))
    """Friction margin the refinement aims for at every holding (fixed or rolling)
    contact: their forces use at most ``1 - target_margin`` of the friction,
    ``|f_t| <= (1 - target_margin) mu |f_n|`` (MODEL.md §4). Where the grasp or the
    torque limits allow less, each step takes the largest common margin that holds and
    the plan reports it. 0 gives the minimum-norm forces on the cones' edges; in [0, 1).
    Default 0.3."""
    cone: str = _setting("exact", Text(choices=("exact", "pyramid")))
    """``"exact"`` (restore the true friction cone by cutting planes) or ``"pyramid"``
    (keep the linearised one). Default "exact"."""
    solver: str = _setting("proxsuite", Text())
    """Name of the qpsolvers backend that solves the QP; a non-empty string.
    Default "proxsuite"."""
    eps_abs: float = _setting(1e-9, Number(gt=0))
    """Absolute accuracy passed to the QP solver (units of the residuals, N or N m);
    > 0. Default 1e-9."""
    torque_limits: bool = _setting(True, Boolean())
    """Boolean. Enforce agents' ``max_torque`` (when given) in the QP. Default true."""

    def _relation_problems(self) -> list[tuple[str, str]]:
        if self.max_normal_force <= self.min_normal_force:
            return [
                (
                    "max_normal_force",
                    f"got {self.max_normal_force:g}; allowed: a number > min_normal_force "
                    f"({self.min_normal_force:g} N)",
                )
            ]
        return []


Settings = TypeVar("Settings", PlannerSettings, AnnealerSettings, ForceSettings)

SETTINGS_TABLES: dict[str, type] = {
    "planner": PlannerSettings,
    "annealer": AnnealerSettings,
    "forces": ForceSettings,
}
"""Scene table name -> settings class."""


def _check_fields(
    cls: type, values: Mapping[str, Any], path: str, problems: Problems
) -> dict[str, Any]:
    """Validate ``values`` (field name -> raw value) against ``cls``'s checks; returns
    the valid ones. Unknown names are reported."""
    checks = {f.name: f.metadata["check"] for f in dataclasses.fields(cls)}
    read_table(values, path, problems, checks)
    valid = {}
    for name, value in values.items():
        if name in checks:
            checked = checks[name].read(value, key_path(path, name), problems)
            if checked is not None:
                valid[name] = checked
    return valid


def _relations(settings: Any, path: str, problems: Problems) -> None:
    for name, message in getattr(settings, "_relation_problems", list)():
        problems.add(key_path(path, name), message)


def read_settings(cls: type[Settings], value: Any, path: str, problems: Problems) -> Settings:
    """Read one settings table (``value`` is ``None`` when the table is absent)."""
    if value is None:
        return cls()
    before = len(problems)
    if not isinstance(value, Mapping):
        read_table(value, path, problems, (f.name for f in dataclasses.fields(cls)))
        return cls()
    settings = cls(**_check_fields(cls, value, path, problems))
    if len(problems) == before:
        _relations(settings, path, problems)
    return settings


def apply_overrides(
    settings: Settings, overrides: Mapping[str, Any], path: str | None = None
) -> Settings:
    """``settings`` with the fields in ``overrides`` replaced, validated like the scene
    table (``path``, e.g. ``"planner"``, prefixes the messages). Raises
    :class:`SceneError` listing every bad override."""
    cls = type(settings)
    if path is None:
        path = next((k for k, c in SETTINGS_TABLES.items() if c is cls), "")
    overrides = _nested_overrides(settings, overrides)
    problems = Problems()
    valid = _check_fields(cls, overrides, path, problems)
    if not problems:
        settings = dataclasses.replace(settings, **valid)
        _relations(settings, path, problems)
    if problems:
        raise SceneError(problems.messages, "(command-line overrides)")
    return settings


def _nested_overrides(settings: Any, overrides: Mapping[str, Any]) -> dict[str, Any]:
    """``overrides`` with dotted keys into a table of overrides (``retry.violation_weight``)
    gathered into that table, as TOML reads them: the table is one setting, and it
    replaces the one ``settings`` has (no merging with its keys)."""
    out: dict[str, Any] = {}
    nested: dict[str, dict[str, Any]] = {}
    for key, value in overrides.items():
        head, dot, rest = str(key).partition(".")
        if dot and head in _override_tables(type(settings)):
            nested.setdefault(head, {})[rest] = value
        else:
            out[key] = value
    for head, values in nested.items():
        base = out.get(head, {})
        base = dict(base) if isinstance(base, Mapping) else {}
        out[head] = {**base, **values}
    return out


def _override_tables(cls: type) -> set[str]:
    return {
        f.name for f in dataclasses.fields(cls) if isinstance(f.metadata["check"], SettingOverrides)
    }


def parse_override(text: str) -> tuple[str, str, Any]:
    """Split a command-line override ``"table.key=value"`` into ``(table, key, value)``;
    ``value`` is read as a TOML value (``0.02``, ``true``, ``"pyramid"``; a bare word is
    taken as a string). Raises :class:`SceneError` when it has no ``table.key=`` part."""
    target, sep, raw = text.partition("=")
    table, dot, key = target.strip().partition(".")
    if not sep or not dot or table not in SETTINGS_TABLES or not key:
        raise SceneError(
            [
                f"override {text!r}: allowed: TABLE.KEY=VALUE with TABLE one of "
                + ", ".join(SETTINGS_TABLES)
            ],
            "(command-line overrides)",
        )
    raw = raw.strip()
    try:
        parsed = tomllib.loads(f"v = {raw}")
    except (tomllib.TOMLDecodeError, RecursionError):
        parsed = {}
    value = parsed["v"] if list(parsed) == ["v"] else raw
    return table, key.strip(), value
