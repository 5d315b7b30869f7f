"""Spatial surfaces: charts, Gauss frames, metric, curvature and torsion (MODEL.md §3.2).

Each surface is a pytree of its dimensions with a chart ``f(u, v)`` in its own frame
(the object's or the fingertip's), m; every chart here has ``f_u x f_v`` along the
outward normal. From the chart's first and second derivatives (written out for each
surface, :func:`chart_derivatives`; the tests check them against automatic
differentiation):

- the Gauss frame ``x = f_u / |f_u|``, ``z`` the outward normal, ``y = z x x``;
- the metric ``M = [[x.f_u, x.f_v], [0, y.f_v]]`` (m; the general form: the ellipsoid's
  chart is not orthogonal);
- the curvature ``K = [[x.z_u, x.z_v], [y.z_u, y.z_v]] M^-1`` (1/m);
- the torsion ``T = [y.x_u, y.x_v] M^-1`` (1/m, a row).

Charts are singular where ``f_u x f_v = 0`` (the sphere's and the ellipsoid's poles
``cos u = 0``). Every closed surface has a second chart, ``chart = 1``, whose poles lie
on the first one's equator, and :func:`recharted` moves a contact coordinate to the
other chart when ``|cos u|`` falls below a threshold. ``u`` is a (2,) array ``(u, v)``,
rad for angles and m for lengths (the plane's and the cylinder's axial coordinate).
``chart`` may be a Python int or a traced one (0 or 1): a traced chart evaluates both
charts' closed forms and selects, with no branch (``lax.cond`` under ``vmap`` runs both
branches anyway, around much larger computations).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array


class Sphere(NamedTuple):
    radius: Array


class Ellipsoid(NamedTuple):
    semi_axes: Array  # (3,) a, b, c along the frame's x, y, z


class Cylinder(NamedTuple):
    """The lateral surface of a cylinder about the frame's z axis."""

    radius: Array


class Plane(NamedTuple):
    """The plane z = 0 of the frame, outward normal +z; ``scale`` carries the dtype."""

    scale: Array


Surface = Sphere | Ellipsoid | Cylinder | Plane


def _axes(surface) -> Array:
    if isinstance(surface, Sphere):
        return jnp.stack([surface.radius] * 3)
    return jnp.asarray(surface.semi_axes)


def chart_point(surface, uv: Array, chart=0) -> Array:
    """The surface point ``f(u, v)`` (3,), m, in the surface's frame. ``chart`` 0 is
    MODEL.md's chart, ``(a cos u cos v, -b cos u sin v, c sin u)`` on a sphere or an
    ellipsoid; chart 1 (spheres and ellipsoids only), ``(a sin u, b cos u cos v, -c cos
    u sin v)``, has its poles on chart 0's equator, at ``+-x`` (``f_u x f_v`` outward in
    both). The point of :func:`chart_derivatives` (under ``jit`` the derivatives it does
    not use are never computed)."""
    return chart_derivatives(surface, uv, chart).f


class Derivatives(NamedTuple):
    """A chart's point and its derivatives at one ``(u, v)`` (3,) each, m per rad or m."""

    f: Array
    f_u: Array
    f_v: Array
    f_uu: Array
    f_uv: Array
    f_vv: Array


def _quadric_derivatives(axes: Array, uv: Array, chart: int) -> Derivatives:
    a, b, c = axes
    cu, su, cv, sv = jnp.cos(uv[0]), jnp.sin(uv[0]), jnp.cos(uv[1]), jnp.sin(uv[1])
    zero = jnp.zeros_like(cu)
    if chart == 0:  # (a cu cv, -b cu sv, c su)
        columns = (
            (a * cu * cv, -b * cu * sv, c * su),
            (-a * su * cv, b * su * sv, c * cu),
            (-a * cu * sv, -b * cu * cv, zero),
            (-a * cu * cv, b * cu * sv, -c * su),
            (a * su * sv, b * su * cv, zero),
            (-a * cu * cv, b * cu * sv, zero),
        )
    else:  # (a su, b cu cv, -c cu sv)
        columns = (
            (a * su, b * cu * cv, -c * cu * sv),
            (a * cu, -b * su * cv, c * su * sv),
            (zero, -b * cu * sv, -c * cu * cv),
            (-a * su, -b * cu * cv, c * cu * sv),
            (zero, b * su * sv, c * su * cv),
            (zero, -b * cu * cv, c * cu * sv),
        )
    return Derivatives(*(jnp.stack(column) for column in columns))


def chart_derivatives(surface, uv: Array, chart=0) -> Derivatives:
    """``f`` and its first and second derivatives at ``uv`` of ``chart``."""
    if isinstance(surface, (Sphere, Ellipsoid)):
        axes = _axes(surface)
        if isinstance(chart, int):
            return _quadric_derivatives(axes, uv, chart)
        first = chart == 0
        return Derivatives(
            *(
                jnp.where(first, d0, d1)
                for d0, d1 in zip(
                    _quadric_derivatives(axes, uv, 0),
                    _quadric_derivatives(axes, uv, 1),
                    strict=True,
                )
            )
        )
    u, v = uv[0], uv[1]
    if isinstance(surface, Cylinder):
        r = surface.radius
        cu, su = jnp.cos(u), jnp.sin(u)
        zero, one = jnp.zeros_like(cu), jnp.ones_like(cu)
        origin = jnp.stack([zero, zero, zero])
        return Derivatives(
            jnp.stack([r * cu, r * su, v]),
            jnp.stack([-r * su, r * cu, zero]),
            jnp.stack([zero, zero, one]),
            jnp.stack([-r * cu, -r * su, zero]),
            origin,
            origin,
        )
    if isinstance(surface, Plane):
        ones = jnp.ones_like(surface.scale) * jnp.ones_like(u)
        zero = jnp.zeros_like(ones)
        origin = jnp.stack([zero, zero, zero])
        return Derivatives(
            jnp.stack([u, v, zero]) * ones,
            jnp.stack([ones, zero, zero]),
            jnp.stack([zero, ones, zero]),
            origin,
            origin,
            origin,
        )
    raise TypeError(f"not a spatial surface: {type(surface).__name__}")


def _norm(v: Array) -> Array:
    return jnp.sqrt(jnp.sum(v * v))


def _frame_from_derivatives(f_u: Array, f_v: Array) -> Array:
    x = f_u / _norm(f_u)
    n = jnp.cross(f_u, f_v)
    z = n / _norm(n)
    y = jnp.cross(z, x)
    return jnp.stack([x, y, z], axis=1)


def gauss_frame(surface, uv: Array, chart=0) -> tuple[Array, Array]:
    """``(point (3,), R (3, 3))``: the surface point and its Gauss frame, columns
    ``x, y, z`` in the surface's frame."""
    d = chart_derivatives(surface, uv, chart)
    return d.f, _frame_from_derivatives(d.f_u, d.f_v)


class Geometry(NamedTuple):
    """Local geometry of a surface at one point (MODEL.md §3.2)."""

    point: Array  # (3,) m
    frame: Array  # (3, 3) Gauss frame, columns x, y, z
    metric: Array  # (2, 2) M, m
    curvature: Array  # (2, 2) K, 1/m
    torsion: Array  # (2,) T, 1/m


def _unit_rate(w: Array, w_rate: Array) -> Array:
    """The rate of ``w / |w|`` for a rate ``w_rate`` of ``w`` (3,)."""
    length = _norm(w)
    unit = w / length
    return (w_rate - unit * (unit @ w_rate)) / length


def local_geometry(surface, uv: Array, chart=0) -> Geometry:
    """Point, Gauss frame, metric, curvature and torsion at ``uv`` of ``chart``: the
    module docstring's formulas, with the frame's rates from the chart's second
    derivatives (``x = f_u / |f_u|``, ``z = n / |n|`` with ``n = f_u x f_v``)."""
    d = chart_derivatives(surface, uv, chart)
    R = _frame_from_derivatives(d.f_u, d.f_v)
    x, y = R[:, 0], R[:, 1]
    n = jnp.cross(d.f_u, d.f_v)
    z_u = _unit_rate(n, jnp.cross(d.f_uu, d.f_v) + jnp.cross(d.f_u, d.f_uv))
    z_v = _unit_rate(n, jnp.cross(d.f_uv, d.f_v) + jnp.cross(d.f_u, d.f_vv))
    x_u, x_v = _unit_rate(d.f_u, d.f_uu), _unit_rate(d.f_u, d.f_uv)
    dtype = d.f.dtype
    M = jnp.array([[x @ d.f_u, x @ d.f_v], [0.0, y @ d.f_v]], dtype=dtype)
    det = M[0, 0] * M[1, 1]  # M is upper triangular
    M_inv = jnp.array([[M[1, 1], -M[0, 1]], [0.0, M[0, 0]]], dtype=dtype) / det
    K = jnp.array([[x @ z_u, x @ z_v], [y @ z_u, y @ z_v]], dtype=dtype) @ M_inv
    T = jnp.array([y @ x_u, y @ x_v], dtype=dtype) @ M_inv
    return Geometry(d.f, R, M, K, T)


def chart_coordinates(surface, point: Array, chart: int) -> Array:
    """The ``(u, v)`` of ``chart`` at a surface ``point`` (3,) (the chart's inverse)."""
    if isinstance(surface, (Sphere, Ellipsoid)):
        a, b, c = _axes(surface)
        px, py, pz = point[0] / a, point[1] / b, point[2] / c
        if chart == 0:
            return jnp.stack([jnp.arcsin(jnp.clip(pz, -1.0, 1.0)), jnp.arctan2(-py, px)])
        return jnp.stack([jnp.arcsin(jnp.clip(px, -1.0, 1.0)), jnp.arctan2(-pz, py)])
    if isinstance(surface, Cylinder):
        return jnp.stack([jnp.arctan2(point[1], point[0]), point[2]])
    if isinstance(surface, Plane):
        return point[:2]
    raise TypeError(f"not a spatial surface: {type(surface).__name__}")


def has_two_charts(surface) -> bool:
    return isinstance(surface, (Sphere, Ellipsoid))


def recharted(surface, uv: Array, chart: Array, psi: Array, threshold: float = 0.5):
    """Move a contact coordinate to the other chart when ``|cos u| < threshold`` (near
    this chart's pole). Returns ``(uv, chart, psi)``: the same point in the new chart,
    and the contact angle grown by the angle ``delta`` from the old Gauss frame's x axis
    to the new one about this surface's own outward normal. (With ``C_f = C_o Q(psi)``
    and ``Q(psi) = Rz(-psi) diag(1, -1, -1)``: ``C_o Rz(delta)`` gives ``Q(psi + delta)``,
    and so does ``C_f Rz(delta)``; the rule is the same on object and finger.) Surfaces
    with one chart are returned as they are. ``chart`` is a traced int (0 or 1)."""
    if not has_two_charts(surface):
        return uv, chart, psi
    near_pole = jnp.abs(jnp.cos(uv[0])) < threshold

    new_chart = 1 - chart
    point = chart_point(surface, uv, chart)
    new_uv = in_chart(chart_coordinates, surface, point, new_chart)
    old_R = gauss_frame(surface, uv, chart)[1]
    new_R = gauss_frame(surface, new_uv, new_chart)[1]
    # Both frames share z; the new x axis at angle delta from the old one about z.
    delta = jnp.arctan2(new_R[:, 0] @ old_R[:, 1], new_R[:, 0] @ old_R[:, 0])
    uv = jnp.where(near_pole, new_uv, uv)
    chart = jnp.where(near_pole, new_chart, chart)
    psi = jnp.where(near_pole, psi + delta, psi)
    return uv, chart, psi


def in_chart(function, surface, uv: Array, chart):
    """``function(surface, uv, chart)`` for a traced ``chart`` (0 or 1), evaluated in
    both charts and selected (no branch); surfaces with one chart always use chart 0."""
    if not has_two_charts(surface):
        return function(surface, uv, 0)
    first = chart == 0
    return jax.tree_util.tree_map(
        lambda a, b: jnp.where(first, a, b), function(surface, uv, 0), function(surface, uv, 1)
    )
