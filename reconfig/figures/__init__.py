"""Figures drawn from scenes and plans (matplotlib, no global backend)."""

from reconfig.figures.scene_view import draw_scene, save_scene_figure

__all__ = ["draw_scene", "save_scene_figure"]
