"""Spatial scene files (dimension = 3): the shipped examples load, and every kind of bad
input is reported with its key and what is allowed, before any planning."""

from __future__ import annotations

import math

import pytest

from reconfig.config.loading import load_scene, parse_scene_text
from reconfig.errors import SceneError
from reconfig.spatial import scene as sp
from tests.paths import ROOT

EXAMPLES = sorted((ROOT / "examples").glob("spatial-*.toml"))
SPHERE = ROOT / "examples" / "spatial-sphere.toml"


def test_every_spatial_example_loads_with_its_parts():
    assert {p.stem for p in EXAMPLES} >= {"spatial-sphere", "spatial-ellipsoid", "spatial-cylinder"}
    for path in EXAMPLES:
        scene = load_scene(path)
        assert scene.dimension == 3 and scene.name == path.stem
        assert len(scene.agents) == 3
        assert all(isinstance(a, sp.SpatialArmSpec) and len(a.dh) == 6 for a in scene.agents)
        kinds = {type(o) for o in scene.environment.obstacles}
        assert sp.MeshObstacle in kinds and sp.BoxObstacle in kinds
        mesh = next(o for o in scene.environment.obstacles if isinstance(o, sp.MeshObstacle))
        assert mesh.resolved.is_file()
        # The goal turns the object by 90 degrees about a horizontal axis.
        qw = scene.object.goal[3] * scene.object.start[3] + sum(
            a * b for a, b in zip(scene.object.goal[4:], scene.object.start[4:], strict=True)
        )
        assert 2 * math.acos(min(1.0, abs(qw))) >= math.pi / 2 - 1e-9


def _problems(text: str) -> list[str]:
    with pytest.raises(SceneError) as info:
        parse_scene_text(text, str(SPHERE))
    return info.value.problems


def _edit(old: str, new: str) -> str:
    text = SPHERE.read_text()
    assert old in text, old
    return text.replace(old, new, 1)


@pytest.mark.parametrize(
    ("old", "new", "key", "fragments"),
    [
        (
            "start = [-0.05, 0.0, 0.30, 1.0, 0.0, 0.0, 0.0]",
            "start = [-0.05, 0.0, 0.30, 1.0, 0.1, 0.0, 0.0]",
            "object.start",
            ["norm", "unit quaternion"],
        ),
        (
            "start = [-0.05, 0.0, 0.30, 1.0, 0.0, 0.0, 0.0]",
            "start = [-0.05, 0.0, 0.30]",
            "object.start",
            ["7 numbers"],
        ),
        ('shape = "sphere"', 'shape = "cube"', "object.shape", ["'sphere', 'ellipsoid'"]),
        ("radius = 0.05", "radius = -0.05", "object.radius", ["> 0"]),
        ("gravity = [0.0, 0.0, -9.81]", "gravity = [0.0, -9.81]", "environment.gravity", ["3"]),
        (
            "gravity = [0.0, 0.0, -9.81]",
            "gravity = [0.0, 0.0, -9.81]\nsupport_friction = 0.3",
            "environment.support_friction",
            ["unknown key", "gravity, obstacles"],
        ),
        (
            'mesh = { path = "meshes/pillar.stl"',
            'mesh = { path = "meshes/missing.stl"',
            "environment.obstacles[0].mesh.path",
            ["not found", "STL or OBJ"],
        ),
        (
            'mesh = { path = "meshes/pillar.stl", pose = [0.0, 0.21, 0.0, 1.0, 0.0, 0.0, 0.0] }',
            "cone = { apex = [0, 0, 0] }",
            "environment.obstacles[0]",
            ["box, sphere, mesh"],
        ),
        (
            "half_extents = [0.6, 0.6, 0.01]",
            "half_extents = [0.6, 0.0, 0.01]",
            "environment.obstacles[1].box.half_extents[1]",
            ["> 0"],
        ),
        (
            "dh = [[0.0, 1.5707963267948966, 0.10, 0.0], ",
            "dh = [[0.0, 1.5707963267948966, 0.10], ",
            "agents[0].dh[0]",
            ["[a, alpha, d, theta_offset]"],
        ),
        (
            "joint_limits = [[-3.0, 3.0], [-2.5, 2.5], ",
            "joint_limits = [[-2.5, 2.5], ",
            "agents[0].joint_limits",
            ["5 pairs for 6 joints"],
        ),
        ("contact = [0.0, -0.0]", "contact = [0.0]", "agents[0].contact", ["(u, v)"]),
        ('kind = "spatial_arm"', 'kind = "planar_arm"', "agents[0].kind", ["'spatial_arm'"]),
        ("tip_radius = 0.012", "tip_radius = 0.012\nlinks = [0.1]", "agents[0].links", ["unknown"]),
    ],
)
def test_bad_spatial_input_names_the_key_and_what_is_allowed(old, new, key, fragments):
    problems = _problems(_edit(old, new))
    hits = [p for p in problems if p.startswith(f"{key}:")]
    assert hits, problems
    assert any(all(f in p for f in fragments) and "allowed" in p for p in hits), hits


def test_a_quaternion_within_the_tolerance_is_normalised():
    text = _edit(
        "goal = [0.05, 0.0, 0.30, 0.7071067811865476, 0.7071067811865476, 0.0, 0.0]",
        "goal = [0.05, 0.0, 0.30, 0.7071068, 0.7071068, 0.0, 0.0]",
    )
    goal = parse_scene_text(text, str(SPHERE)).object.goal
    assert math.isclose(sum(x * x for x in goal[3:]), 1.0, abs_tol=1e-15)
    assert math.isclose(goal[3], goal[4])
