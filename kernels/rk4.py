"""Fixed-step classical Runge-Kutta (RK4) for a scalar-state ODE ``du/ds = rate(u)``.

Used to advance a contact's boundary parameter ``u`` along arc length ``s`` (m) on a
curve whose parameter speed varies (an ellipse): ``rate(u) = 1 / (ds/du)``. Works
elementwise on any batch shape; the step count is static.
"""

from __future__ import annotations

from collections.abc import Callable

from jax import Array


def rk4(rate: Callable[[Array], Array], u: Array, h: Array, substeps: int) -> Array:
    """``u`` after ``substeps`` RK4 steps of size ``h`` (so ``substeps * h`` in all)."""
    for _ in range(substeps):
        k1 = rate(u)
        k2 = rate(u + 0.5 * h * k1)
        k3 = rate(u + 0.5 * h * k2)
        k4 = rate(u + h * k3)
        u = u + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return u
