"""The viewer's :class:`~reconfig.viewer.view_data.PlanView` of a plan: each world builds
its own (``reconfig.planar.plan_view``, ``reconfig.spatial.plan_view``), chosen by the
world table."""

from __future__ import annotations

from collections.abc import Mapping

from reconfig.config import scene as sc
from reconfig.errors import ReconfigError
from reconfig.viewer.view_data import PlanView
from reconfig.world import world_for

__all__ = ["PlanView", "plan_view"]


def plan_view(scene: sc.Scene, plan: Mapping, max_frames: int = 120) -> PlanView:
    """The :class:`PlanView` of ``plan`` (a FORMATS.md document of ``scene``), at most
    ``max_frames`` frames; :class:`ReconfigError` for a bad ``max_frames`` or a plan
    that does not match the scene."""
    if max_frames < 1:
        raise ReconfigError(f"max_frames: {max_frames}; allowed: an integer >= 1")
    return world_for(scene).plan_view(scene, plan, max_frames)
