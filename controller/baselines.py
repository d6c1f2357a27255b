"""The paper's baselines: passive, traditional backstepping, Back-CFC and Back-PPF.

All are full-state designs on the nominal model (12) (nominal mass and valve gain, no dead-zone
knowledge, gravity known as ``d_2 = -g``, the road unknown and taken as zero):

    xdot_2 = x_5 + f_2,   f_2 = (-k_s*(x_1 - x_3) - c_a*(x_2 - x_4))/m_s0 - g
    xdot_5 = f_3 + g_3*u, f_3 = -kappa*(x_2 - x_4)*x_5/L,  g_3 = kappa*R*T*q_as/(m_s0*L),  L = z_as0 + x_1 - x_3
    xdot_4 = (k_s*(x_1 - x_3) + c_a*(x_2 - x_4) - m_s0*x_5 + m_s0*g - k_st*x_3 - c_at*x_4)/m_u

Traditional backstepping and Back-PPF differentiate their virtual controls analytically (the "explosion of
complexity" the command filter avoids): ``alpha_1`` is ``-k_1*x_1`` or the PPF law (49), and

    alpha_2 = -c_1 - f_2 - k_2*e_2 + alphadot_1,   e_2 = x_2 - alpha_1,   c_1 = x_1 or beta*z_1
    u = (-f_3 - e_2 - k_3*e_3 + alphadot_2)/g_3,   e_3 = x_5 - alpha_2

Back-CFC replaces the derivatives by two command filters (19) and compensates their error with (21),
using the compensated errors ``z_i = e_i - mu_i`` in the cross terms, as command-filtered backstepping does:

    alpha_1 = -k_1*e_1,  alpha_2 = -z_1 - f_2 - k_2*e_2 + xdot_2^c,  u = (-f_3 - z_2 - k_3*e_3 + xdot_3^c)/g_3
"""

from __future__ import annotations

from . import command_filter, ppf
from .params import ControllerGains


def nominal(y, g: ControllerGains):
    """``(f_2, f_3, g_3, xdot_2, xdot_4)`` of the nominal model at the measured state."""
    x1, x2, x3, x4, x5 = y[0], y[1], y[2], y[3], y[4]
    L = g.z_as0 + x1 - x3
    d, dv = x1 - x3, x2 - x4
    f2 = (-g.k_s * d - g.c_a * dv) / g.m_s0 - g.g
    f3 = -g.kappa * dv * x5 / L
    g3 = g.kappa * g.R * g.T * g.q_as / (g.m_s0 * L)
    xdot4 = (g.k_s * d + g.c_a * dv - g.m_s0 * x5 + g.m_s0 * g.g - g.k_st * x3 - g.c_at * x4) / g.m_u
    return f2, f3, g3, x5 + f2, xdot4


def _step1_plain(y, xdot2, g: ControllerGains):
    """``(alpha_1, alphadot_1, alphaddot_1, c_1, cdot_1)`` for ``alpha_1 = -k_1*x_1``."""
    return -g.k1 * y[0], -g.k1 * y[1], -g.k1 * xdot2, y[0], y[1]


def _step1_ppf(y, t, xdot2, g: ControllerGains):
    """The same for the PPF law (49), differentiated analytically along the nominal model.

    With ``phi = x_1/lambda`` and ``r(phi) = (z(phi) - c)/z'(phi)``: ``alpha_1 = -k_1*lambda*r + phi*lambdadot``
    and ``c_1 = beta*z_1 = z'*(z - c)/lambda``. Returns also whether the bound (40) was broken.
    """
    lam, lam1, lam2, lam3 = ppf.bound(t, g.lambda_0, g.lambda_inf, g.gamma)
    phi, violated = ppf.clamp_phi(y[0] / lam, g.tau_min, g.tau_max, g.ppf_margin)
    q = ppf.transform(phi, g.tau_min, g.tau_max) - g.ppf_offset
    q1, q2, q3 = ppf.dz_dphi(phi, g.tau_min, g.tau_max)
    r = q / q1
    r1 = 1.0 - q * q2 / (q1 * q1)
    r2 = -(q1 * q2 + q * q3) / (q1 * q1) + 2.0 * q * q2 * q2 / (q1 * q1 * q1)
    phid = (y[1] - phi * lam1) / lam
    phidd = (xdot2 - 2.0 * phid * lam1 - phi * lam2) / lam
    k1 = g.k1
    alpha1 = -k1 * lam * r + phi * lam1
    alpha1d = -k1 * (lam1 * r + lam * r1 * phid) + phid * lam1 + phi * lam2
    alpha1dd = (
        -k1 * (lam2 * r + 2.0 * lam1 * r1 * phid + lam * (r2 * phid * phid + r1 * phidd))
        + phidd * lam1
        + 2.0 * phid * lam2
        + phi * lam3
    )
    c1 = q1 * q / lam
    c1d = (q2 * q + q1 * q1) * phid / lam - q1 * q * lam1 / (lam * lam)
    return alpha1, alpha1d, alpha1dd, c1, c1d, violated, lam


def backstepping_law(y, t: float, g: ControllerGains, use_ppf: bool):
    """Command ``u`` [V] of traditional backstepping (``use_ppf=False``) or Back-PPF, and the PPF flag."""
    f2, f3, g3, xdot2, xdot4 = nominal(y, g)
    violated = False
    if use_ppf:
        alpha1, alpha1d, alpha1dd, c1, c1d, violated, _ = _step1_ppf(y, t, xdot2, g)
    else:
        alpha1, alpha1d, alpha1dd, c1, c1d = _step1_plain(y, xdot2, g)
    e2 = y[1] - alpha1
    alpha2 = -c1 - f2 - g.k2 * e2 + alpha1d
    f2dot = (-g.k_s * (y[1] - y[3]) - g.c_a * (xdot2 - xdot4)) / g.m_s0
    alpha2d = -c1d - f2dot - g.k2 * (xdot2 - alpha1d) + alpha1dd
    e3 = y[4] - alpha2
    return (-f3 - e2 - g.k3 * e3 + alpha2d) / g3, violated


# ---- Back-CFC: states xi (filter 1), xi (filter 2), mu_1, mu_2, mu_3 ------------------------------------
CFC_STATES = 7


class CfcLaw:
    """Algebraic signals of Back-CFC at one (state, measurement)."""

    __slots__ = ("u", "alpha1", "alpha2", "x2c", "x3c")

    def __init__(self, x, y, g: ControllerGains):
        f2, f3, g3, _, _ = nominal(y, g)
        e1 = y[0]
        self.alpha1 = -g.k1 * e1
        self.x2c, x2c_dot = command_filter.outputs(x[0], x[1], g.rho_m)
        self.x3c, x3c_dot = command_filter.outputs(x[2], x[3], g.rho_m)
        e2 = y[1] - self.x2c
        z1, z2 = e1 - x[4], e2 - x[5]
        self.alpha2 = -z1 - f2 - g.k2 * e2 + x2c_dot
        e3 = y[4] - self.x3c
        self.u = (-f3 - z2 - g.k3 * e3 + x3c_dot) / g3


def cfc_initial_state(y, g: ControllerGains) -> list[float]:
    x = [0.0] * CFC_STATES
    x[0] = CfcLaw(x, y, g).alpha1
    x[2] = CfcLaw(x, y, g).alpha2
    return x


def cfc_rhs(t: float, x, y, g: ControllerGains) -> list[float]:
    return cfc_derivatives(x, CfcLaw(x, y, g), g)


def cfc_derivatives(x, law: CfcLaw, g: ControllerGains) -> list[float]:
    d1 = command_filter.rhs(x[0], x[1], law.alpha1, g.rho_m, g.o_m_cfc)
    d2 = command_filter.rhs(x[2], x[3], law.alpha2, g.rho_m, g.o_m_cfc)
    mu1, mu2, mu3 = x[4], x[5], x[6]
    dmu1 = -g.k1 * mu1 + mu2 + (law.x2c - law.alpha1)
    dmu2 = -g.k2 * mu2 - mu1 + mu3 + (law.x3c - law.alpha2)
    dmu3 = -g.k3 * mu3 - mu2
    return [*d1, *d2, dmu1, dmu2, dmu3]
