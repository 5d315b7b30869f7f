"""The world interface: every stage of planning that depends on the scene's dimension,
behind one set of method names (as jaxlie's ``MatrixLieGroup`` serves SO2, SE2, SO3 and
SE3). :func:`world_for` is the one place that chooses a world from ``dimension``.

A world is stateless; each method takes the scene. The packages ``reconfig.planar``
(``dimension = 2``, poses ``(x, y, theta)``) and ``reconfig.spatial`` (``dimension = 3``,
poses ``(x, y, z, qw, qx, qy, qz)``) implement it with the same module and function
names, so one :class:`ModuleWorld` serves both. The pipeline, the command line, the
sweeps, the scene loader and the verifier go through it and never ask which world they
have; the worlds never import this module (imports run one way).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any, Protocol

import numpy as np

from reconfig.errors import ReconfigError


class Lattice(Protocol):
    """A world's A* over object poses, built once per scene (``reconfig.search``)."""

    def search(self, start, goal, blocked=(), progress=None): ...
    def shortcut(self, poses, blocked=()) -> np.ndarray: ...


class JoinedPlan(Protocol):
    """The accepted segments joined into the plan's steps, forces refined once more."""

    poses: np.ndarray
    """(S, pose) object poses of the plan's steps."""
    forces: Any
    """The final refinement's report (``solved``, ``status``, ``reason``, ``forces``)."""

    def document(self, *, status: str, message: str, seed: int, subgoals, stats) -> dict: ...


class World(Protocol):
    """What the dimension-free code asks of a world."""

    name: str
    """"planar" or "spatial"."""
    dimension: int

    # Object poses.
    def interpolate(self, a, b, fraction: float) -> np.ndarray:
        """The pose ``fraction`` of the way from ``a`` to ``b`` along their screw."""

    def motion_size(self, a, b) -> tuple[float, float]:
        """``(translation m, rotation rad)`` of the motion from pose ``a`` to ``b``."""

    # Reading scenes.
    def read_scene(self, top: Mapping, problems, base_dir) -> dict:
        """``{"object", "environment", "agents"}`` read from a scene's top-level table
        (each None where it has problems, which go to ``problems``); ``base_dir``: the
        scene file's folder, for files it names (None for a scene from text)."""

    # reconfig check / show.
    def check(self, scene): ...
    def format_check(self, report) -> str: ...
    def validate_start(self, scene) -> None: ...
    def save_scene_figure(self, scene, output): ...

    # reconfig plan.
    def lattice(self, scene) -> Lattice: ...
    def initial_state(self, scene): ...
    def local_planner(self, scene, settings=None): ...
    def join(self, scene, accepted: list) -> JoinedPlan: ...

    # reconfig verify, figures, animate.
    def joint_mismatches(self, plan: dict, scene) -> list[str]:
        """What keeps the plan's joint angles from matching the scene's agents and robots
        (empty when they match); the plan lists the scene's agents in order."""

    def plan_checks(self, plan: dict, scene, **options) -> list: ...
    def save_plan_path_figure(self, path, scene, plan: Mapping): ...
    def save_plan_animation(self, output, scene, plan: Mapping, fps: float, max_frames: int): ...
    def plan_view(self, scene, plan: Mapping, max_frames: int):
        """The browser viewer's ``PlanView`` of ``plan`` (``reconfig.viewer``)."""


WORLD_PACKAGES = {2: "reconfig.planar", 3: "reconfig.spatial"}
"""The package of each world, by scene dimension. Every world package has the same
modules with the same public names (``scene.read_world``, ``grasp_check.check_grasp``,
``plan_steps.join_segments``, ``plan_checks.plan_checks``, ...) and a ``world`` module
with what differs in kind (pose arithmetic, the lattice, the planner, ``show``)."""
DIMENSIONS = tuple(WORLD_PACKAGES)
"""The scene dimensions there is a world for."""


class ModuleWorld:
    """The :class:`World` of one world package (:data:`WORLD_PACKAGES`): each method calls
    the package's function of the same role. Modules are imported on first use, so
    reading a scene does not load the planner."""

    def __init__(self, dimension: int, package: str):
        self.dimension = dimension
        self.package = package
        self.name = package.rsplit(".", 1)[-1]

    def _module(self, name: str):
        return importlib.import_module(f"{self.package}.{name}")

    def interpolate(self, a, b, fraction: float) -> np.ndarray:
        return self._module("world").interpolate(a, b, fraction)

    def motion_size(self, a, b) -> tuple[float, float]:
        return self._module("world").motion_size(a, b)

    def read_scene(self, top, problems, base_dir) -> dict:
        return self._module("scene").read_world(top, problems, base_dir)

    def check(self, scene):
        return self._module("grasp_check").check_grasp(scene)

    def format_check(self, report) -> str:
        return self._module("grasp_check").format_report(report)

    def validate_start(self, scene) -> None:
        self._module("grasp_check").validate_grasp(scene)

    def save_scene_figure(self, scene, output):
        return self._module("world").save_scene_figure(scene, output)

    def lattice(self, scene) -> Lattice:
        return self._module("world").lattice(scene)

    def initial_state(self, scene):
        return self._module("world").initial_state(scene)

    def local_planner(self, scene, settings=None):
        return self._module("world").local_planner(scene, settings)

    def join(self, scene, accepted: list) -> JoinedPlan:
        return self._module("plan_steps").join_segments(scene, accepted)

    def joint_mismatches(self, plan: dict, scene) -> list[str]:
        return self._module("world").joint_mismatches(plan, scene)

    def plan_checks(self, plan: dict, scene, **options) -> list:
        return self._module("plan_checks").plan_checks(plan, scene, **options)

    def save_plan_path_figure(self, path, scene, plan):
        return self._module("plan_path").save_plan_path_figure(path, scene, plan)

    def save_plan_animation(self, output, scene, plan, fps: float, max_frames: int):
        return self._module("animation").save_plan_animation(
            output, scene, plan, fps=fps, max_frames=max_frames
        )

    def plan_view(self, scene, plan, max_frames: int):
        return self._module("plan_view").plan_view(scene, plan, max_frames)


_WORLDS = {d: ModuleWorld(d, package) for d, package in WORLD_PACKAGES.items()}


def world_of_dimension(dimension: int) -> World:
    """The world of scenes with this ``dimension`` (2 or 3)."""
    if isinstance(dimension, bool) or dimension not in _WORLDS:
        raise ReconfigError(f"dimension: got {dimension!r}; allowed: 2 (planar) or 3 (spatial)")
    return _WORLDS[dimension]


def world_for(scene) -> World:
    """The world of ``scene`` (its ``dimension``)."""
    return world_of_dimension(scene.dimension)


def scene_reader(dimension: int) -> Callable:
    """The reader of a scene's world tables for ``dimension`` (``read_scene`` of its
    world)."""
    return world_of_dimension(dimension).read_scene
