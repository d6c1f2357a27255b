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


def rk4_step(rhs: Callable, t: float, x, h: float, u, p, k1=None) -> list[float]:
    """One classical Runge-Kutta step of size ``h``; ``k1`` may be given if the caller already evaluated
    ``rhs(t, x, u, p)`` (the controller does, to read its event flags at the step's start)."""
    hh = 0.5 * h
    if k1 is None:
        k1 = rhs(t, x, u, p)
    k2 = rhs(t + hh, [a + hh * b for a, b in zip(x, k1)], u, p)
    k3 = rhs(t + hh, [a + hh * b for a, b in zip(x, k2)], u, p)
    k4 = rhs(t + h, [a + h * b for a, b in zip(x, k3)], u, p)
    h6 = h / 6.0
    return [a + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4) for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4)]


def rk4(rhs: Callable, t: float, x: Sequence[float], dt: float, n: int, u, p) -> list[float]:
    """Advance ``x' = rhs(t, x, u, p)`` from ``t`` over ``dt`` with ``n`` classical Runge-Kutta steps.

    ``u`` is held constant over the interval (zero-order hold of the inputs). Sub-step times are
    ``t + i*h``, counted in integers, never accumulated.
    """
    h = dt / n
    x = list(x)
    for i in range(n):
        x = rk4_step(rhs, t + i * h, x, h, u, p)
    return x
