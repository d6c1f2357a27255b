"""Fuzzy state observer (29) and serial-parallel estimation model (35)-(37).

Observer states ``xhat = (xhat_1, xhat_2, xhat_5)`` driven by the output error ``xtilde_1 = y - xhat_1``:

    xhat_1' = xhat_2 + fhat_1 + a_1*xtilde_1                     (fhat_1 = 0: f_1 = 0 is known)
    xhat_2' = xhat_5 + fhat_2 + a_2*xtilde_1
    xhat_5' = ghat*u + fhat_3 + a_3*xtilde_1                                               (29)

Serial-parallel model ``xhh`` with the same fuzzy terms, evaluated at the estimates, corrected by the
prediction error ``nu = xhat - xhh`` (36):

    xhh_i' = [same drift as (29)] + varpi_i*nu_i     =>     nu_i' = a_i*xtilde_1 - varpi_i*nu_i      (35), (37)
"""

from __future__ import annotations


def observer_rhs(xhat, xtilde_1: float, f2: float, f3: float, gu: float, a: tuple[float, float, float]):
    """Derivatives of (29); ``gu`` is ``ghat*u``."""
    return (xhat[1] + a[0] * xtilde_1, xhat[2] + f2 + a[1] * xtilde_1, gu + f3 + a[2] * xtilde_1)


def serial_parallel_rhs(xhat, xhh, f2: float, f3: float, gu: float, varpi: tuple[float, float, float]):
    """Derivatives of (35)."""
    return (
        xhat[1] + varpi[0] * (xhat[0] - xhh[0]),
        xhat[2] + f2 + varpi[1] * (xhat[1] - xhh[1]),
        gu + f3 + varpi[2] * (xhat[2] - xhh[2]),
    )
