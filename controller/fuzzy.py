"""Fuzzy logic system, eq. (13)-(16): Gaussian memberships, product inference, normalised basis (15).

With three Gaussian sets per input on a full rule grid the normalised basis (15) factorises: the product
of memberships divided by the sum over all rules equals the product of each input's normalised
memberships. So ``S(x1, x2, x5) = n(x1) (x) n(x2) (x) n(x5)`` (outer product, rule order i, j, k).
"""

from __future__ import annotations

import math


def memberships(x: float, s: float) -> tuple[float, float, float]:
    """Gaussian memberships ``exp(-((x - c)/s)**2)`` for centres ``(-s, 0, s)`` and width ``s``."""
    d0, d1, d2 = (x + s) / s, x / s, (x - s) / s
    return math.exp(-d0 * d0), math.exp(-d1 * d1), math.exp(-d2 * d2)


def normalized(x: float, s: float) -> tuple[float, float, float]:
    """Memberships divided by their sum, computed stably far outside the sets (softmax of ``-d**2``)."""
    d0, d1, d2 = (x + s) / s, x / s, (x - s) / s
    q0, q1, q2 = d0 * d0, d1 * d1, d2 * d2
    m = min(q0, q1, q2)
    e0, e1, e2 = math.exp(m - q0), math.exp(m - q1), math.exp(m - q2)
    total = e0 + e1 + e2
    return e0 / total, e1 / total, e2 / total


def basis(*factors: tuple[float, ...]) -> list[float]:
    """Normalised basis (15) over the rule grid of the given per-input normalised memberships."""
    out = list(factors[0])
    for n in factors[1:]:
        out = extend(out, n)
    return out


def extend(grid: list[float], n: tuple[float, ...]) -> list[float]:
    """The basis of one more input: every rule of ``grid`` times each membership of ``n`` (rule order i, j, k)."""
    return [a * b for a in grid for b in n]


def dot(theta, s) -> float:
    """``theta^T S`` (16), summed left to right in plain floating point.

    Not ``sum()``: CPython 3.12 made ``sum()`` of floats compensated, so results would depend on the host's
    Python minor. This loop gives the same bits on every CPython (and equals ``sum()`` of 3.11 and older).
    """
    acc = 0.0
    for a, b in zip(theta, s):
        acc += a * b
    return acc
