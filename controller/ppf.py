"""Prescribed performance function and transform, eq. (39)-(45).

    lambda(t) = (lambda_0 - lambda_inf)*exp(-gamma*t) + lambda_inf                        (39)
    -tau_min*lambda < e_1 < tau_max*lambda                                                 (40)
    Q(z) = (tau_max*e^z - tau_min*e^-z)/(e^z + e^-z),   e_1 = lambda*Q(z)                  (41), (42)
    z = 0.5*ln((phi + tau_min)/(tau_max - phi)),  phi = e_1/lambda                         (43)
    z_1 = z - 0.5*ln(tau_min/tau_max)                                                      (44)
    zdot_1 = beta*(xdot_1 - e_1*lambdadot/lambda),
    beta = (1/(2*lambda))*(1/(phi + tau_min) - 1/(phi - tau_max))                          (45)

The logarithm needs ``-tau_min < phi < tau_max``. When ``e_1`` breaks a bound, ``phi`` is held at
``ppf_margin`` inside it so the law stays finite, and the caller counts the violation: it is never hidden.
"""

from __future__ import annotations

import math


def bound(t: float, lambda_0: float, lambda_inf: float, gamma: float) -> tuple[float, float, float, float]:
    """``lambda`` (39) and its first three time derivatives at ``t``."""
    a = (lambda_0 - lambda_inf) * math.exp(-gamma * t)
    return a + lambda_inf, -gamma * a, gamma * gamma * a, -gamma * gamma * gamma * a


def Q(z: float, tau_min: float, tau_max: float) -> float:
    """Smooth, strictly increasing map (41) from R onto (-tau_min, tau_max)."""
    ez, emz = math.exp(z), math.exp(-z)
    return (tau_max * ez - tau_min * emz) / (ez + emz)


def clamp_phi(phi: float, tau_min: float, tau_max: float, margin: float) -> tuple[float, bool]:
    """``phi`` kept inside ``(-tau_min, tau_max)`` by ``margin``; the flag says the bound (40) was broken."""
    lo, hi = -tau_min + margin, tau_max - margin
    if phi < lo:
        return lo, True
    if phi > hi:
        return hi, True
    return phi, False


def transform(phi: float, tau_min: float, tau_max: float) -> float:
    """``z`` of (43): the inverse of ``Q``."""
    return 0.5 * math.log((phi + tau_min) / (tau_max - phi))


def dz_dphi(phi: float, tau_min: float, tau_max: float) -> tuple[float, float, float]:
    """First three derivatives of ``z(phi)`` (43); ``beta`` of (45) is ``dz/dphi / lambda``."""
    a, b = 1.0 / (phi + tau_min), 1.0 / (tau_max - phi)
    return 0.5 * (a + b), 0.5 * (b * b - a * a), a * a * a + b * b * b
