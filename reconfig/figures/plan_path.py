"""A plan document read for drawing, in either world: its steps as arrays in the scene's
agent order (:func:`plan_arrays`), the steps a figure shows (:func:`evenly_spaced`) and
a figure's title (:func:`plan_title`).

Every vector is in the world frame: poses ``(x, y, theta)`` (planar) or
``(x, y, z, qw, qx, qy, qz)`` (spatial), points in metres, forces in newtons (the force
each agent applies *on the object*). The planar plan-path figure is
:mod:`reconfig.planar.plan_path`, the spatial one :mod:`reconfig.spatial.plan_path`.
"""

from __future__ import annotations

import textwrap
from collections.abc import Collection, Mapping
from dataclasses import dataclass

import numpy as np

from reconfig.config import scene as sc
from reconfig.errors import ReconfigError
from reconfig.io.plan_file import require_same_world

__all__ = ["CONTACT_MODES", "PlanArrays", "evenly_spaced", "plan_arrays", "plan_title"]

CONTACT_MODES = ("fixed", "roll", "slide")
"""The contact modes a plan names (FORMATS.md)."""


@dataclass(frozen=True)
class PlanArrays:
    """A plan's steps as arrays, agents in ``scene.agents`` order (N steps, n agents,
    d = the scene's dimension); every vector in the world frame."""

    poses: np.ndarray
    """(N, 3) planar poses (x, y, theta) m and rad, or (N, 7) spatial poses
    (x, y, z, qw, qx, qy, qz)."""
    q: tuple[np.ndarray, ...]
    """Per agent, (N, L) joint angles, rad."""
    points: np.ndarray
    """(N, n, d) contact points, m."""
    normals: np.ndarray
    """(N, n, d) the object's outward unit normals at the contacts."""
    forces: np.ndarray
    """(N, n, d) forces the agents apply on the object, N."""
    modes: np.ndarray
    """(N, n) mode names ("fixed", "roll", "slide") of the motion from each step to the
    next."""
    subgoals: np.ndarray
    """(S, 3) or (S, 7) subgoal poses."""
    joints: np.ndarray | None = None
    """(N, J) spatial: the robots' joint vectors (``reconfig.spatial.robot_model``)."""

    @property
    def steps(self) -> int:
        return len(self.poses)


def plan_arrays(scene: sc.Scene, plan: Mapping, modes: Collection[str] | None = None) -> PlanArrays:
    """The steps of ``plan`` (a FORMATS.md plan document, as :func:`reconfig.io.plan_file.
    read_plan` returns it) as arrays in ``scene``'s agent order (planar or spatial);
    :class:`ReconfigError` if the plan's dimension or contacts do not match the scene,
    or (when ``modes`` is given) a contact's mode is not one of ``modes``."""
    require_same_world(plan, scene)
    d = scene.dimension
    steps = plan.get("steps") or []
    if not steps:
        raise ReconfigError("the plan has no steps; allowed: a non-empty steps list")
    agents = scene.agents
    names = [a.name for a in agents]
    n = len(agents)
    joint = "link" if d == 2 else "DH row"  # what each joint angle goes with
    poses = np.empty((len(steps), 3 if d == 2 else 7))
    own = [getattr(a, "kind", "") != "robot_tip" for a in agents]  # robot_tip: no q
    q = [np.empty((len(steps), len(a.links) if o else 0)) for a, o in zip(agents, own, strict=True)]
    points, normals, forces = (np.empty((len(steps), n, d)) for _ in range(3))
    mode_names = np.empty((len(steps), n), dtype=object)
    for k, step in enumerate(steps):
        poses[k] = step["object_pose"]
        by_name = {c["agent"]: c for c in step["contacts"]}
        if sorted(by_name) != sorted(names) or len(step["contacts"]) != n:
            raise ReconfigError(
                f"steps[{k}].contacts: agents {[c['agent'] for c in step['contacts']]}; "
                f"allowed: one contact per scene agent {names}"
            )
        for i, agent in enumerate(agents):
            contact = by_name[agent.name]
            if own[i] and len(contact.get("q", [])) != len(agent.links):
                raise ReconfigError(
                    f"steps[{k}].contacts[{agent.name}].q: {len(contact['q'])} joint angles; "
                    f"allowed: {len(agent.links)}, one per {joint} of agent {agent.name!r}"
                )
            if modes is not None and contact["mode"] not in modes:
                raise ReconfigError(
                    f"steps[{k}].contacts[{agent.name}].mode: {contact['mode']!r}; "
                    f"allowed: one of {', '.join(modes)}"
                )
            if own[i]:
                q[i][k] = contact["q"]
            points[k, i] = contact["point"]
            normals[k, i] = contact["normal"]
            forces[k, i] = contact["force"]
            mode_names[k, i] = contact["mode"]
    width = poses.shape[1]
    subgoals = np.asarray(plan.get("subgoals") or np.empty((0, width)), float).reshape(-1, width)
    return PlanArrays(poses, tuple(q), points, normals, forces, mode_names, subgoals)


def evenly_spaced(steps: int, count: int) -> np.ndarray:
    """At most ``count`` distinct step indices spread evenly over ``range(steps)``, the
    first and the last included."""
    count = max(1, min(int(count), steps))
    if count == 1:
        return np.array([0] if steps == 1 else [steps - 1])
    return np.unique(np.round(np.linspace(0, steps - 1, count)).astype(int))


def plan_title(scene: sc.Scene, plan: Mapping, steps: int, width: int = 80) -> str:
    """``"<scene>: <status>, N steps"``, and the message (wrapped) if the plan failed."""
    status = plan.get("status", "?")
    title = f"{scene.name}: {status}, {steps} step{'s' if steps != 1 else ''}"
    message = str(plan.get("message") or "").strip()
    if status != "solved" and message:
        title += "\n" + textwrap.fill(message, width=width)
    return title
