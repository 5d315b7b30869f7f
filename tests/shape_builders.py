"""Small named shape builders and hypothesis strategies shared by the tests."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from hypothesis import strategies as st

from kernels.planar import shapes
from reconfig.planar.scene import max_corner_radius

__all__ = ["max_corner_radius", "regular_polygon", "convex_polygons", "planar_shapes"]


def regular_polygon(n: int, circumradius: float, phase: float = 0.0) -> np.ndarray:
    angles = phase + 2 * np.pi * np.arange(n) / n
    return circumradius * np.stack([np.cos(angles), np.sin(angles)], axis=1)


@st.composite
def convex_polygons(draw, min_vertices=3, max_vertices=7):
    """A convex CCW polygon: vertices at sorted angles on an ellipse, centred near 0."""
    n = draw(st.integers(min_vertices, max_vertices))
    gaps = np.array(draw(st.lists(st.floats(0.5, 1.5), min_size=n, max_size=n)))
    angles = np.cumsum(gaps) / np.sum(gaps) * 2 * np.pi + draw(st.floats(0, 2 * np.pi))
    rx, ry = draw(st.floats(0.03, 0.08)), draw(st.floats(0.03, 0.08))
    return np.stack([rx * np.cos(angles), ry * np.sin(angles)], axis=1)


@st.composite
def planar_shapes(draw):
    """Any object shape with float64 parameters."""
    kind = draw(st.sampled_from(["disc", "ellipse", "rounded_polygon"]))
    if kind == "disc":
        return shapes.Disc(jnp.asarray(draw(st.floats(0.02, 0.1))))
    if kind == "ellipse":
        return shapes.Ellipse(
            jnp.asarray(draw(st.floats(0.02, 0.1))), jnp.asarray(draw(st.floats(0.02, 0.1)))
        )
    vertices = draw(convex_polygons())
    radius = draw(st.floats(0.05, 0.8)) * max_corner_radius(vertices)
    return shapes.rounded_polygon(vertices, radius)


def ellipse_shape(a=0.06, b=0.04) -> shapes.Ellipse:
    return shapes.Ellipse(jnp.asarray(a), jnp.asarray(b))


def rounded_square(side=0.1, radius=0.01) -> shapes.RoundedPolygon:
    h = side / 2
    return shapes.rounded_polygon(np.array([[-h, -h], [h, -h], [h, h], [-h, h]]), radius)
