"""Second-order command filter, eq. (19), and the error compensation (21), (53), (64).

    xi_1' = rho_m*xi_2
    xi_2' = -2*rho_m*o_m*xi_2 - rho_m*(xi_1 - alpha)                                      (19)

gives ``x^c = xi_1`` and ``xdot^c = rho_m*xi_2``; its transfer function is
``X^c(s)/alpha(s) = rho_m**2/(s**2 + 2*o_m*rho_m*s + rho_m**2)``. The compensators follow (21):

    mu_i' = -k_i*mu_i - mu_{i-1} + mu_{i+1} + (x^c_{i+1} - alpha_i)                         (21)

with ``g_i = 1`` (the chain of (12)); the proposed controller has no ``mu_1``, so (53) is
``mu_2' = -k_2*mu_2 + mu_3 + (x_3^c - alpha_2)`` and (64) is ``mu_3' = -k_3*mu_3 - mu_2``.
"""

from __future__ import annotations


def rhs(xi_1: float, xi_2: float, alpha: float, rho_m: float, o_m: float) -> tuple[float, float]:
    """Derivatives of the filter state (19)."""
    return rho_m * xi_2, -2.0 * rho_m * o_m * xi_2 - rho_m * (xi_1 - alpha)


def outputs(xi_1: float, xi_2: float, rho_m: float) -> tuple[float, float]:
    """``(x^c, xdot^c)`` of the filter."""
    return xi_1, rho_m * xi_2


def frequency_response(w: float, rho_m: float, o_m: float) -> complex:
    """``X^c/alpha`` at angular frequency ``w`` [rad/s]."""
    s = 1j * w
    return rho_m**2 / (s * s + 2.0 * o_m * rho_m * s + rho_m**2)
