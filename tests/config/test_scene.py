"""Tests of reconfig.config.scene and reconfig.config.settings: one test per error path,
round trips,
hashing, the shipped examples, and fuzzing (the reader raises only SceneError)."""

from __future__ import annotations

import dataclasses
import hashlib
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from reconfig.config.loading import load_scene, override_settings, parse_scene, parse_scene_text
from reconfig.config.scene import Scene
from reconfig.config.settings import (
    AnnealerSettings,
    ForceSettings,
    PlannerSettings,
    apply_overrides,
    parse_override,
)
from reconfig.errors import SceneError
from reconfig.planar.scene import Disc, Ellipse, PlanarArmSpec, RoundedPolygon, max_corner_radius
from tests.paths import example_scenes
from tests.scenes import (
    PENTAGON,
    SCENES,
    boundary_point,
    disc_scene,
    ellipse_scene,
    obstacle_scene,
    parse_path,
    rounded_polygon_scene,
    toml_text,
    with_key,
    without_key,
)

EXAMPLES = example_scenes(2)  # the planar scenes


def problems_of(scene: dict) -> list[str]:
    with pytest.raises(SceneError) as info:
        parse_scene(scene, source="test.toml")
    assert info.value.source == "test.toml"
    return info.value.problems


def assert_problem(problems: list[str], path: str, *fragments: str) -> None:
    """Some problem is about ``path`` (it starts with it) and contains every fragment
    and an ``allowed`` clause."""
    for problem in problems:
        if problem.startswith(f"{path}:") and all(f in problem for f in (*fragments, "allowed")):
            return
    listing = "\n".join(problems)
    raise AssertionError(f"no problem about {path!r} with {fragments}; got:\n{listing}")


# --------------------------------------------------------------------------------------
# Error paths: one mutation of a valid scene each
# --------------------------------------------------------------------------------------

E, D, P, O = "ellipse", "disc", "rounded_polygon", "obstacle"  # noqa: E741
DELETE = object()
SQUARE = [[0.0, 0.0], [0.05, 0.0], [0.05, 0.05], [0.0, 0.05]]
NOT_CONVEX = [[0.0, 0.0], [0.05, 0.0], [0.05, 0.05], [0.025, 0.02], [0.0, 0.05]]
CLOCKWISE = SQUARE[::-1]
TWO = [[0.0, 0.0], [0.05, 0.0]]
REPEATED = [[0.0, 0.0], [0.05, 0.0], [0.05, 0.0], [0.05, 0.05], [0.0, 0.05]]
COLLINEAR = [[0.0, 0.0], [0.025, 0.0], [0.05, 0.0], [0.05, 0.05], [0.0, 0.05]]
STAR = [PENTAGON[i] for i in (0, 2, 4, 1, 3)]  # all left turns, winds twice
POLYGON_CASES = [
    (NOT_CONVEX, "not convex"),
    (CLOCKWISE, "clockwise"),
    (TWO, "got 2 vertices"),
    (REPEATED, "repeated"),
    (COLLINEAR, "collinear"),
    (STAR, "crosses itself"),
]

CASES = [
    # (scene, key path to change, new value or DELETE, problem path, fragments)
    # unknown keys, at every level; a key of another shape is unknown too
    (E, "colour", "red", "colour", ["unknown key", "agents", "dimension"]),
    (E, "object.colour", 1, "object.colour", ["unknown key", "semi_axes", "mass"]),
    (E, "object.radius", 0.05, "object.radius", ["unknown key", "'ellipse'", "semi_axes"]),
    (D, "object.semi_axes", [0.1, 0.1], "object.semi_axes", ["unknown key", "radius"]),
    (P, "object.radius", 0.05, "object.radius", ["unknown key", "corner_radius"]),
    (E, "environment.wind", 1, "environment.wind", ["unknown key", "support_friction"]),
    (O, "environment.obstacles[0].box", {}, "environment.obstacles[0].box", ["polygon"]),
    (E, "agents[1].elbow", 1, "agents[1].elbow", ["unknown key", "joint_limits"]),
    (E, "agents[0].dh", [[0.1]], "agents[0].dh", ["unknown key", "'planar_arm'", "links"]),
    (O, "planner.speed", 1, "planner.speed", ["unknown key", "position_step"]),
    (O, "annealer.steps", 1, "annealer.steps", ["unknown key", "chains"]),
    (O, "forces.qp", 1, "forces.qp", ["unknown key", "eps_abs"]),
    (E, "forces", {"Cone": "exact"}, "forces.Cone", ["unknown key", "cone"]),
    # missing required keys
    *[
        (E, key, DELETE, key, ["missing required key"])
        for key in (
            "name",
            "dimension",
            "object",
            "environment",
            "agents",
            "object.shape",
            "object.mass",
            "object.start",
            "object.goal",
            "object.semi_axes",
            "environment.gravity",
            "environment.support_friction",
            "agents[2].name",
            "agents[0].kind",
            "agents[0].base",
            "agents[0].links",
            "agents[1].joint_limits",
            "agents[0].tip_radius",
            "agents[0].link_radius",
            "agents[0].friction",
            "agents[0].contact",
        )
    ],
    (D, "object.radius", DELETE, "object.radius", ["missing required key", "> 0"]),
    (P, "object.vertices", DELETE, "object.vertices", ["missing required key", "convex"]),
    (P, "object.corner_radius", DELETE, "object.corner_radius", ["missing required key"]),
    (
        O,
        "environment.obstacles[0].polygon",
        DELETE,
        "environment.obstacles[0].polygon",
        ["missing required key", "counter-clockwise"],
    ),
    # wrong types: booleans are not numbers, floats are not integers, NaN and inf
    (E, "object.mass", True, "object.mass", ["a boolean", "finite number > 0 (kg)"]),
    (D, "object.radius", "5cm", "object.radius", ["a string", "finite number > 0 (m)"]),
    (E, "object.semi_axes", 0.06, "object.semi_axes", ["a list of 2 numbers"]),
    (E, "name", 3, "name", ["an integer", "non-empty string"]),
    (E, "name", "", "name", ["non-empty string"]),
    (E, "dimension", "2", "dimension", ["a string", "allowed: 2"]),
    (E, "dimension", True, "dimension", ["a boolean", "allowed: 2"]),
    (E, "dimension", 2.0, "dimension", ["a float", "allowed: 2"]),
    (E, "object", 5, "object", ["a table"]),
    (E, "environment", [1], "environment", ["a table"]),
    (E, "agents", {"name": "x"}, "agents", ["array of tables"]),
    (E, "agents", [{"name": "x"}, 3], "agents", ["array of tables"]),
    (E, "agents[0].links", [0.15, True, 0.04], "agents[0].links[1]", ["finite number > 0"]),
    (E, "agents[0].name", 7, "agents[0].name", ["non-empty string"]),
    (E, "planner", 3, "planner", ["a table", "position_step"]),
    (O, "planner.max_expansions", 5.0, "planner.max_expansions", ["a float", "integer"]),
    (O, "annealer.chains", True, "annealer.chains", ["a boolean", "integer"]),
    (O, "annealer.parallel_tempering", 1, "annealer.parallel_tempering", ["boolean"]),
    (O, "forces.solver", "", "forces.solver", ["non-empty string"]),
    (O, "forces.solver", 3, "forces.solver", ["non-empty string"]),
    (O, "forces.cone", "round", "forces.cone", ["'exact', 'pyramid'"]),
    (O, "forces.torque_limits", "yes", "forces.torque_limits", ["boolean"]),
    (E, "object.mass", math.nan, "object.mass", ["not finite", "> 0"]),
    (E, "object.start[1]", math.inf, "object.start[1]", ["not finite", "finite number"]),
    (E, "environment.gravity[1]", -math.inf, "environment.gravity[1]", ["not finite"]),
    (
        E,
        "environment.support_friction",
        10**400,
        "environment.support_friction",
        ["not finite"],
    ),
    (E, "agents[0].contact", "left", "agents[0].contact", ["finite number"]),
    (E, "agents[0].contact", math.nan, "agents[0].contact", ["not finite", "finite number"]),
    # wrong lengths; planar poses are 3 numbers
    (E, "object.semi_axes", [0.06, 0.04, 0.02], "object.semi_axes", ["got 3", "list of 2"]),
    (E, "environment.gravity", [0.0, 0.0, -9.81], "environment.gravity", ["list of 2"]),
    (
        E,
        "object.start",
        [0, 0, 0, 1, 0, 0, 0],
        "object.start",
        ["got 7", "3 numbers (x, y, theta)", "dimension = 2"],
    ),
    (E, "object.goal", [0.0, 0.3], "object.goal", ["got 2", "3 numbers", "dimension = 2"]),
    (E, "agents[2].base", [0.1, 0.2], "agents[2].base", ["got 2", "3 numbers"]),
    (P, "object.vertices[1]", [0.05, 0.0, 0.0], "object.vertices[1]", ["list of 2"]),
    (E, "agents[0].links", [], "agents[0].links", ["got 0", "non-empty list"]),
    (
        E,
        "agents[0].joint_limits",
        [[-1, 1], [-1, 1]],
        "agents[0].joint_limits",
        ["2 pairs for 3 links", "per link (3)"],
    ),
    (E, "agents[1].joint_limits", [], "agents[1].joint_limits", ["per link (3)"]),
    (E, "agents[1].joint_limits[0]", [-1, 0, 1], "agents[1].joint_limits[0]", ["list of 2"]),
    (
        E,
        "agents[1].joint_limits[0]",
        [1.0, -1.0],
        "agents[1].joint_limits[0]",
        ["lower < upper"],
    ),
    (
        E,
        "agents[1].joint_limits[2]",
        [0.5, 0.5],
        "agents[1].joint_limits[2]",
        ["lower < upper"],
    ),
    (E, "agents[0].max_torque", [1.0, 1.0], "agents[0].max_torque", ["per link (3)"]),
    (E, "agents[0].max_torque", [1.0, 0.0, 1.0], "agents[0].max_torque[1]", ["> 0 (N m)"]),
    # non-positive sizes and masses; negative friction
    (D, "object.radius", 0, "object.radius", ["got 0", "> 0 (m)"]),
    (D, "object.radius", -0.05, "object.radius", ["> 0 (m)"]),
    (E, "object.semi_axes", [0.06, 0.0], "object.semi_axes[1]", ["> 0 (m)"]),
    (P, "object.corner_radius", 0.0, "object.corner_radius", ["> 0 (m)"]),
    (E, "agents[0].links", [0.15, -0.12, 0.04], "agents[0].links[1]", ["> 0 (m)"]),
    (E, "agents[0].tip_radius", 0, "agents[0].tip_radius", ["> 0 (m)"]),
    (E, "agents[2].link_radius", -1, "agents[2].link_radius", ["> 0 (m)"]),
    (E, "object.mass", 0, "object.mass", ["> 0 (kg)"]),
    (E, "agents[1].friction", -0.1, "agents[1].friction", [">= 0"]),
    (E, "environment.support_friction", -0.3, "environment.support_friction", [">= 0"]),
    # dimension, shape, agents
    (E, "dimension", 1, "dimension", ["got 1", "allowed: 2"]),
    # a planar file marked spatial is read by the spatial schema, which names its shape
    (E, "dimension", 3, "object.shape", ["'ellipse'", "'sphere', 'ellipsoid', 'cylinder'"]),
    (
        E,
        "object.shape",
        "triangle",
        "object.shape",
        ["'triangle'", "'disc', 'ellipse', 'rounded_polygon'"],
    ),
    (E, "agents", [], "agents", ["at least one"]),
    (E, "agents[1].name", "top", "agents[1].name", ["duplicate", "agents[0].name", "unique"]),
    (E, "agents[0].kind", "spatial_arm", "agents[0].kind", ["'planar_arm'"]),
    # polygons: the rounded polygon's vertices and obstacles
    *[
        (P, "object.vertices", poly, "object.vertices", [what, "convex"])
        for poly, what in POLYGON_CASES
    ],
    *[
        (
            O,
            "environment.obstacles[0].polygon",
            poly,
            "environment.obstacles[0].polygon",
            [what, "counter-clockwise"],
        )
        for poly, what in POLYGON_CASES
    ],
    (O, "environment.obstacles", [], None, []),  # no obstacles is fine: not an error
    (
        O,
        "environment.obstacles",
        {"polygon": SQUARE},
        "environment.obstacles",
        ["array of tables"],
    ),
    (
        O,
        "environment.obstacles[0].polygon[2]",
        [0.015, "x"],
        "environment.obstacles[0].polygon[2][1]",
        ["finite number"],
    ),
    (
        P,
        "object.corner_radius",
        0.05,
        "object.corner_radius",
        ["too large", "<= 0.0404497", "largest"],
    ),
    # settings: types and ranges
    *[
        (O, f"{table}.{key}", value, f"{table}.{key}", [allowed])
        for table, key, value, allowed in [
            ("planner", "position_step", 0, "> 0 (m)"),
            ("planner", "angle_step", -0.1, "> 0 (rad)"),
            ("planner", "rotation_weight", -0.1, ">= 0 (m/rad)"),
            ("planner", "clearance", -0.001, ">= 0 (m)"),
            ("planner", "max_expansions", 0, "integer >= 1"),
            ("planner", "max_replans", -1, "integer >= 0"),
            ("planner", "max_step_translation", 0.0, "> 0 (m)"),
            ("planner", "max_step_rotation", -1, "> 0 (rad)"),
            ("planner", "min_holding_contacts", -1, "integer >= 0"),
            ("planner", "min_holding_contacts", 1.5, "integer"),
            ("annealer", "chains", 0, "integer >= 1"),
            ("annealer", "iterations", -5, "integer >= 1"),
            ("annealer", "block_iterations", 0, "integer >= 1"),
            ("annealer", "steps_per_segment", 0, "integer >= 1"),
            ("annealer", "initial_temperature", -1.0, ">= 0"),
            ("annealer", "final_temperature_ratio", 0.0, "> 0 and <= 1"),
            ("annealer", "final_temperature_ratio", 1.5, "> 0 and <= 1"),
            ("annealer", "temperature_quantile", 0.0, "> 0 and <= 1"),
            ("annealer", "temperature_quantile", 1.2, "> 0 and <= 1"),
            ("annealer", "proposal_shrink", -0.5, ">= 0"),
            ("annealer", "cold_share", 1.5, ">= 0 and <= 1"),
            ("annealer", "cold_factor", 0.0, "> 0 and <= 1"),
            ("annealer", "final_descent", 1.0, ">= 0 and < 1"),
            ("annealer", "restart_stalled", 1, "boolean"),
            ("annealer", "retry", 3, "a table of [annealer] settings among"),
            ("annealer", "retry.chains", 64, "unknown key; allowed keys in [annealer.retry]"),
            ("annealer", "retry.cold_share", 2.0, ">= 0 and <= 1"),
            ("annealer", "retry.method", "descent", "one of 'annealing', 'greedy'"),
            ("annealer", "mode_flip_probability", 1.1, ">= 0 and <= 1"),
            ("annealer", "mode_flip_probability", -0.1, ">= 0 and <= 1"),
            ("annealer", "proposal_scale", 0, "> 0 (m)"),
            ("annealer", "seed", -1, "integer >= 0"),
            ("annealer", "seed", 2**32, "<= 4294967295"),
            ("forces", "min_normal_force", 0, "> 0 (N)"),
            ("forces", "max_normal_force", 0.05, "> min_normal_force (0.1 N)"),
            ("forces", "eps_abs", 0, "> 0"),
            ("forces", "target_margin", 1.0, ">= 0 and < 1"),
            ("forces", "target_margin", -0.1, ">= 0 and < 1"),
        ]
    ],
]


def _case_id(case) -> str:
    scene, path, value, _, _ = case
    what = "delete" if value is DELETE else repr(value)[:24]
    return f"{scene}:{path}={what}"


@pytest.mark.parametrize("case", CASES, ids=[_case_id(c) for c in CASES])
def test_error_path(case):
    scene_name, path, value, problem_path, fragments = case
    scene = SCENES[scene_name]()
    scene = without_key(scene, path) if value is DELETE else with_key(scene, path, value)
    if problem_path is None:
        assert isinstance(parse_scene(scene), Scene)
        return
    assert_problem(problems_of(scene), problem_path, *fragments)


@pytest.mark.parametrize("case", CASES[:40:7], ids=[_case_id(c) for c in CASES[:40:7]])
def test_error_path_through_toml_text(case):
    """The same problems come back when the scene arrives as TOML text."""
    scene_name, path, value, problem_path, fragments = case
    scene = SCENES[scene_name]()
    scene = without_key(scene, path) if value is DELETE else with_key(scene, path, value)
    with pytest.raises(SceneError) as info:
        parse_scene_text(toml_text(scene))
    assert_problem(info.value.problems, problem_path, *fragments)


def test_largest_corner_radius_is_the_fillet_bound():
    # A regular pentagon: turning angle 72 degrees, edge = 2 R sin(36 deg).
    side = 2 * 0.05 * math.sin(math.radians(36))
    expected = side / (2 * math.tan(math.radians(36)))
    assert max_corner_radius(PENTAGON) == pytest.approx(expected, rel=1e-4)
    # A 2 x 1 rectangle: the short edges limit the radius to 0.5.
    assert max_corner_radius([[0, 0], [2, 0], [2, 1], [0, 1]]) == pytest.approx(0.5)
    ok = with_key(rounded_polygon_scene(), "object.corner_radius", 0.99 * expected)
    assert parse_scene(ok).object.shape.corner_radius == pytest.approx(0.99 * expected)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(0, 2 * math.pi, exclude_max=True), min_size=3, max_size=9, unique=True),
    st.floats(0.01, 1.0),
)
def test_polygons_on_a_circle_are_accepted_and_reversed_ones_rejected(angles, size):
    """Points on a circle in angular order make a convex CCW polygon."""
    angles = sorted(angles)
    assume(np.diff([*angles, angles[0] + 2 * math.pi]).min() > 1e-3)  # not nearly collinear
    polygon = [[size * math.cos(a), size * math.sin(a)] for a in angles]
    largest = max_corner_radius(polygon)
    scene = with_key(rounded_polygon_scene(), "object.vertices", polygon)
    assert parse_scene(with_key(scene, "object.corner_radius", 0.999 * largest))
    assert_problem(
        problems_of(with_key(scene, "object.corner_radius", 1.001 * largest)),
        "object.corner_radius",
        "too large",
    )
    assert_problem(problems_of(with_key(scene, "object.vertices", polygon[::-1])),
                   "object.vertices", "clockwise")  # fmt: skip


# --------------------------------------------------------------------------------------
# File-level errors
# --------------------------------------------------------------------------------------


def _load_problems(path) -> list[str]:
    with pytest.raises(SceneError) as info:
        load_scene(path)
    assert info.value.source == str(path)
    return info.value.problems


def test_missing_file(tmp_path):
    path = tmp_path / "nope.toml"
    assert_problem(_load_problems(path), str(path), "file not found")


def test_unreadable_file(tmp_path):
    assert_problem(_load_problems(tmp_path), str(tmp_path), "cannot read")


def test_not_utf8(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes(toml_text(ellipse_scene()).replace("tiny", "caf\u00e9").encode("latin-1"))
    assert_problem(_load_problems(path), str(path), "not valid UTF-8", "byte")


def test_toml_syntax_error_gives_line_and_column(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text('name = "x"\ndimension = = 2\n', encoding="utf-8")
    assert_problem(_load_problems(path), str(path), "TOML syntax error", "line 2", "column")


# --------------------------------------------------------------------------------------
# Everything is reported, valid scenes round-trip
# --------------------------------------------------------------------------------------


def test_every_problem_is_reported_not_just_the_first():
    scene = ellipse_scene()
    scene = with_key(scene, "object.mass", -1.0)
    scene = with_key(scene, "environment.colour", "blue")
    scene = without_key(scene, "agents[1].links")
    scene = with_key(scene, "agents[2].joint_limits[1]", [2.0, 1.0])
    scene = with_key(scene, "annealer", {"chains": 0})
    problems = problems_of(scene)
    assert_problem(problems, "object.mass", "> 0")
    assert_problem(problems, "environment.colour", "unknown key")
    assert_problem(problems, "agents[1].links", "missing required key")
    assert_problem(problems, "agents[2].joint_limits[1]", "lower < upper")
    assert_problem(problems, "annealer.chains", ">= 1")
    assert len(problems) == 5
    assert str(SceneError(problems, "x.toml")).count("\n  - ") == 5


def test_valid_scene_round_trips_into_dataclasses():
    scene = parse_scene(obstacle_scene(), source="scenes/tiny.toml", sha256="abc")
    assert scene.name == "tiny-obstacle" and scene.dimension == 2
    assert scene.source == "scenes/tiny.toml" and scene.sha256 == "abc"
    assert scene.base_dir == Path("scenes")
    assert scene.object.shape == Ellipse(semi_axes=(0.06, 0.04))
    assert scene.object.mass == 0.4
    assert scene.object.start == (0.0, 0.30, 0.0)
    assert scene.object.goal == (0.05, 0.30, 1.5707963)
    env = scene.environment
    assert env.gravity == (0.0, 0.0) and env.support_friction == 0.3
    assert env.obstacles[0].vertices[2] == (0.015, 0.252)
    assert [a.name for a in scene.agents] == ["top", "left", "right"]
    top = scene.agents[0]
    assert isinstance(top, PlanarArmSpec) and top.kind == "planar_arm"
    assert top.links == (0.15, 0.12, 0.04)
    assert top.joint_limits == ((-2.8, 2.8),) * 3
    assert (top.tip_radius, top.link_radius, top.friction) == (0.012, 0.008, 0.6)
    assert top.base == pytest.approx((0.0, 0.53, -math.pi / 2), abs=1e-6)
    assert top.max_torque is None
    assert scene.planner == PlannerSettings(position_step=0.02, max_expansions=1000)
    assert scene.annealer == AnnealerSettings(chains=8, parallel_tempering=True, seed=7)
    assert scene.forces == ForceSettings(cone="pyramid", max_normal_force=20.0)
    assert isinstance(scene.forces.max_normal_force, float)  # an int is fine for a float
    with pytest.raises(dataclasses.FrozenInstanceError):
        scene.name = "other"  # type: ignore[misc]


def test_other_shapes_and_defaults():
    disc = parse_scene(disc_scene())
    assert disc.object.shape == Disc(radius=0.05)
    assert disc.environment.gravity == (0.0, -9.81) and disc.environment.obstacles == ()
    assert disc.agents[0].max_torque == (2.0, 1.5, 0.5)
    assert disc.planner == PlannerSettings() and disc.forces == ForceSettings()
    assert disc.planner.angle_step == math.pi / 16 and disc.source is None
    assert disc.sha256 == "" and disc.base_dir is None
    polygon = parse_scene(rounded_polygon_scene()).object.shape
    assert isinstance(polygon, RoundedPolygon) and polygon.corner_radius == 0.01
    assert polygon.vertices[1] == (0.04755, -0.01545)


@pytest.mark.parametrize("name", sorted(SCENES))
def test_toml_text_parses_like_the_dict(name):
    data = SCENES[name]()
    text = toml_text(data)
    from_text = parse_scene_text(text, source="t.toml")
    assert dataclasses.replace(from_text, sha256="") == parse_scene(data, source="t.toml")
    assert from_text.sha256 == hashlib.sha256(text.encode()).hexdigest()


def test_sha256_is_that_of_the_file_bytes(tmp_path):
    path = tmp_path / "scene.toml"
    data = ("# a comment, \u00e9\r\n" + toml_text(ellipse_scene())).encode()
    path.write_bytes(data)
    scene = load_scene(path)
    assert scene.sha256 == hashlib.sha256(data).hexdigest()
    assert scene.source == str(path) and scene.base_dir == tmp_path


# --------------------------------------------------------------------------------------
# Settings overrides
# --------------------------------------------------------------------------------------


def test_overrides_are_validated_like_the_tables():
    planner = apply_overrides(PlannerSettings(), {"position_step": 0.02, "max_replans": 0})
    assert planner == PlannerSettings(position_step=0.02, max_replans=0)
    with pytest.raises(SceneError) as info:
        apply_overrides(PlannerSettings(), {"position_step": -1, "speed": 3})
    assert_problem(info.value.problems, "planner.position_step", "> 0")
    assert_problem(info.value.problems, "planner.speed", "unknown key", "clearance")
    with pytest.raises(SceneError) as info:
        apply_overrides(ForceSettings(), {"min_normal_force": 60.0})
    assert_problem(info.value.problems, "forces.max_normal_force", "> min_normal_force")
    assert parse_override("forces.cone=pyramid") == ("forces", "cone", "pyramid")
    assert parse_override("annealer.seed = 3") == ("annealer", "seed", 3)
    assert parse_override("annealer.parallel_tempering=true")[2] is True
    with pytest.raises(SceneError):
        parse_override("seed=3")
    scene = parse_scene(ellipse_scene())
    changed = override_settings(scene, {"annealer.seed": 3, "forces.cone": "pyramid"})
    assert changed.annealer.seed == 3 and changed.forces.cone == "pyramid"
    assert changed.planner == scene.planner and scene.annealer.seed == 0
    with pytest.raises(SceneError) as info:
        override_settings(scene, {"annealer.seed": -3, "solver.x": 1})
    assert_problem(info.value.problems, "solver.x", "unknown setting", "planner")


def test_the_retry_table_is_one_setting_read_in_a_scene_and_in_overrides():
    data = with_key(ellipse_scene(), "annealer.retry", {"cold_share": 0.5, "method": "greedy"})
    annealer = parse_scene(data).annealer
    assert annealer.retry == (("cold_share", 0.5), ("method", "greedy"))
    retry = annealer.for_retry()
    assert (retry.cold_share, retry.method, retry.restart_stalled) == (0.5, "greedy", True)
    assert (
        dataclasses.replace(retry, cold_share=annealer.cold_share, method="annealing") == annealer
    )
    # The default retry runs hot independent chains and changes nothing else.
    default = AnnealerSettings()
    assert default.restart_stalled and default.cold_share == 1.0
    assert default.for_retry() == dataclasses.replace(
        default, restart_stalled=False, cold_share=0.0
    )
    # Dotted overrides gather into one table that replaces the scene's.
    changed = apply_overrides(annealer, {"retry.violation_weight": 2.0, "retry.cold_share": 0.1})
    assert changed.retry == (("cold_share", 0.1), ("violation_weight", 2.0))
    cleared = apply_overrides(annealer, {"retry": {}})
    assert cleared.for_retry() == cleared == dataclasses.replace(annealer, retry=())
    with pytest.raises(SceneError) as info:
        apply_overrides(annealer, {"retry.parallel_tempering": True, "retry.method": "greedy"})
    assert_problem(info.value.problems, "annealer.retry", 'only with method "annealing"')
    with pytest.raises(SceneError) as info:
        apply_overrides(annealer, {"retry.seed": 3})
    assert_problem(info.value.problems, "annealer.retry.seed", "unknown key", "cold_share")


# --------------------------------------------------------------------------------------
# Shipped examples
# --------------------------------------------------------------------------------------


def test_there_are_examples():
    assert {p.stem for p in EXAMPLES} >= {
        "three-arms-ellipse", "three-arms-ellipse-obstacle", "disc-vertical", "rounded-polygon",
    }  # fmt: skip


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_loads(path):
    scene = load_scene(path)
    assert scene.name == path.stem and scene.dimension == 2
    assert scene.sha256 == hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_arms_can_reach_their_initial_contacts(path):
    """At start, with the last link pointing from the fingertip centre towards the base,
    the wrist lies in the annulus the first two links can reach, and the contact faces
    the arm (its outward normal is within 35 degrees of the direction to the base)."""
    scene = load_scene(path)
    x, y, theta = scene.object.start
    R = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
    for agent in scene.agents:
        p_object_contact, n_object = boundary_point(scene.object.shape, agent.contact)
        p_world_contact = np.array([x, y]) + R @ p_object_contact
        p_world_tip = p_world_contact + agent.tip_radius * (R @ n_object)
        to_base = np.array(agent.base[:2]) - p_world_tip
        to_base /= np.linalg.norm(to_base)
        p_world_wrist = p_world_tip + agent.links[-1] * to_base
        reach = np.linalg.norm(p_world_wrist - np.array(agent.base[:2]))
        l1, l2 = agent.links[:2]
        assert abs(l1 - l2) <= reach <= l1 + l2, agent.name
        assert float((R @ n_object) @ to_base) > math.cos(math.radians(35)), agent.name
        # the base faces the object centre
        towards_object = math.atan2(y - agent.base[1], x - agent.base[0])
        assert math.cos(agent.base[2] - towards_object) > math.cos(math.radians(5))


# --------------------------------------------------------------------------------------
# Fuzzing: the reader raises SceneError and nothing else
# --------------------------------------------------------------------------------------

KEYS = sorted(
    {"name", "dimension", "object", "environment", "agents", "planner", "annealer"}
    | {"forces", "shape", "radius", "semi_axes", "vertices", "corner_radius", "mass"}
    | {"start", "goal", "gravity", "support_friction", "obstacles", "polygon", "kind"}
    | {"base", "links", "joint_limits", "tip_radius", "link_radius", "friction", "contact"}
    | {"max_torque", "seed", "chains", "cone", "solver"}
)
SCALARS = (
    st.none()
    | st.booleans()
    | st.integers(min_value=-(2**70), max_value=2**70)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=8)
    | st.sampled_from(["disc", "ellipse", "rounded_polygon", "planar_arm", "exact"])
    | st.sampled_from([2, 3, 0.0, 0.05, -1.0])
)
VALUES = st.recursive(
    SCALARS,
    lambda inner: (
        st.lists(inner, max_size=6)
        | st.dictionaries(st.sampled_from(KEYS) | st.text(max_size=5), inner, max_size=6)
    ),
    max_leaves=30,
)
TOKENS = [
    "\n", " ", "=", "[", "]", "[[", "]]", "{", "}", ",", ".", '"', "'", "#", "name",
    "dimension", "object", "agents", "shape", "2", "3", "0.05", "-1", "nan", "inf",
    "true", "1979-05-27", '"disc"', "[object]", "[[agents]]", "[environment]", "\\",
    "\x00", "\ufeff", "é",
]  # fmt: skip
FUZZ = settings(max_examples=150, deadline=None)


def _only_scene_errors(call) -> None:
    try:
        result = call()
    except SceneError:
        return
    assert isinstance(result, Scene)


@FUZZ
@given(st.binary(max_size=300))
def test_arbitrary_bytes_raise_only_scene_error(tmp_path_factory, data):
    path = tmp_path_factory.getbasetemp() / "fuzz.toml"
    path.write_bytes(data)
    _only_scene_errors(lambda: load_scene(path))


@FUZZ
@given(st.lists(st.sampled_from(TOKENS), max_size=40).map("".join) | st.text(max_size=80))
def test_toml_ish_text_raises_only_scene_error(text):
    _only_scene_errors(lambda: parse_scene_text(text))


@FUZZ
@given(VALUES)
def test_random_nested_data_raises_only_scene_error(data):
    _only_scene_errors(lambda: parse_scene(data))


def _paths(node, prefix="") -> list[str]:
    if isinstance(node, dict):
        items = [(f"{prefix}.{k}" if prefix else k, v) for k, v in node.items()]
    elif isinstance(node, list):
        items = [(f"{prefix}[{i}]", v) for i, v in enumerate(node)]
    else:
        return []
    return [p for path, value in items for p in (path, *_paths(value, path))]


@FUZZ
@given(st.sampled_from(sorted(SCENES)), st.data())
def test_mutated_valid_scenes_raise_only_scene_error(name, data):
    scene = SCENES[name]()
    path = data.draw(st.sampled_from(_paths(scene)))
    if data.draw(st.booleans()):
        scene = with_key(scene, path, data.draw(VALUES))
    else:
        scene = without_key(scene, path)
    _only_scene_errors(lambda: parse_scene(scene))
    assert parse_path(path)  # the mutation helpers understand every path they list


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(sorted(SCENES)), st.data())
def test_mutated_toml_text_raises_only_scene_error(name, data):
    text = toml_text(SCENES[name]())
    at = data.draw(st.integers(0, len(text)))
    cut = data.draw(st.integers(0, 5))
    insert = data.draw(st.lists(st.sampled_from(TOKENS), max_size=4).map("".join))
    _only_scene_errors(lambda: parse_scene_text(text[:at] + insert + text[at + cut :]))


EXAMPLE_BYTES = {p.stem: p.read_bytes() for p in EXAMPLES}


@FUZZ
@given(st.sampled_from(sorted(EXAMPLE_BYTES)), st.data())
def test_truncated_or_corrupted_example_files_raise_only_scene_error(tmp_path_factory, name, data):
    """A shipped scene cut short anywhere, or with some bytes replaced by arbitrary ones
    (non-UTF-8 among them), loads or fails with a SceneError, nothing else."""
    raw = bytearray(EXAMPLE_BYTES[name])
    if data.draw(st.booleans()):
        raw = raw[: data.draw(st.integers(0, len(raw)))]
    else:
        for _ in range(data.draw(st.integers(1, 4))):
            at = data.draw(st.integers(0, len(raw) - 1))
            raw[at] = data.draw(st.integers(0, 255))
    path = tmp_path_factory.getbasetemp() / "corrupt.toml"
    path.write_bytes(bytes(raw))
    _only_scene_errors(lambda: load_scene(path))


@settings(max_examples=40, deadline=None)
@given(st.sampled_from(sorted(EXAMPLE_BYTES)), st.integers(0, 10_000), st.binary(max_size=3))
def test_the_commands_print_an_error_not_a_traceback_for_broken_scenes(
    tmp_path_factory, name, cut, junk
):
    """``reconfig check`` and ``plan`` on a cut or corrupted scene: exit 2 with one error
    message, or (when what is left is still a valid scene) get past validation."""
    import contextlib
    import io

    from reconfig.app.cli import main

    raw = EXAMPLE_BYTES[name]
    cut = cut % (len(raw) + 1)
    path = tmp_path_factory.getbasetemp() / "broken.toml"
    path.write_bytes(raw[:cut] + junk)
    try:
        load_scene(path)
    except SceneError:
        out = str(tmp_path_factory.getbasetemp() / "plan-out")
        for command in (["check", str(path)], ["plan", str(path), "-o", out, "-q"]):
            err = io.StringIO()
            with contextlib.redirect_stderr(err):
                assert main(command) == 2
            assert err.getvalue().startswith("error: ") and "Traceback" not in err.getvalue()
