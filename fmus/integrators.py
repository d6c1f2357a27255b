"""Fixed-step integrators on plain Python sequences (no numpy: the states are small and scalar code is faster).

Used identically by the FMUs and by the in-process reference stepping, so both give the same bits.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence


def substeps(dt: float, max_step: float) -> int:
    """Number of equal sub-steps of at most ``max_step`` that cover ``dt`` (at least one).

    The tolerance of 1e-9 keeps ``dt == k * max_step`` from rounding up to ``k + 1``.
    """
    return max(1, math.ceil(dt / max_step - 1e-9))


def rk4(rhs: Callable, t: float, x: Sequence[float], dt: float, n: int, u, p) -> list[float]:
    """Advance ``x' = rhs(t, x, u, p)`` from ``t`` over ``dt`` with ``n`` classical Runge-Kutta steps.

    ``u`` is held constant over the interval (zero-order hold of the inputs). Sub-step times are
    ``t + i*h``, counted in integers, never accumulated.
    """
    h = dt / n
    x = list(x)
    m = len(x)
    for i in range(n):
        ti = t + i * h
        k1 = rhs(ti, x, u, p)
        x2 = [x[j] + 0.5 * h * k1[j] for j in range(m)]
        k2 = rhs(ti + 0.5 * h, x2, u, p)
        x3 = [x[j] + 0.5 * h * k2[j] for j in range(m)]
        k3 = rhs(ti + 0.5 * h, x3, u, p)
        x4 = [x[j] + h * k3[j] for j in range(m)]
        k4 = rhs(ti + h, x4, u, p)
        x = [x[j] + (h / 6.0) * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]) for j in range(m)]
    return x
