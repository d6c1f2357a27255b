"""The proposed adaptive fuzzy output-feedback controller (Section III), as one ODE with explicit state.

Reads only ``y = x_1 = z_s``. Per evaluation (``x_d = 0``, so ``e_1 = x_1``; docs/model.md reads the ``x_1`` of
(45) and (49) as ``e_1``):

    z_1, beta                 PPF transform (43)-(45) of e_1
    alpha_1 = -k_1*z_1/beta + e_1*lambdadot/lambda                                         (49)
    e_2 = xhat_2 - x_2^c,  z_2 = e_2 - mu_2                                                 (51), (52)
    alpha_2 = -beta*z_1 - theta_2^T S_2 - k_2*e_2 - a_2*xtilde_1 + xdot_2^c                 (58)
    e_3 = xhat_5 - x_3^c,  z_3 = e_3 - mu_3                                                 (62), (63)
    u = (-theta_3^T S_3 - a_3*xtilde_1 + xdot_3^c - k_3*e_3 - e_2) / ghat                   (69)
    ghat = max(theta_G^T S_G, guard_fraction*g3_nominal)            (docs/model.md's guard, also in both observers)

and the states evolve by the observer (29), the serial-parallel model (35), the command filters (19)
(fed by alpha_1 and alpha_2), the compensators (53), (64) and the adaptive laws

    theta_2' = omega_2*((z_2 + nu_2/varsigma_2)*S_2 - xi_2*theta_2)                         (59)
    theta_3' = omega_3*((z_3 + nu_3/varsigma_3)*S_3 - xi_3*theta_3)                         (71)
    theta_G' = omega_G*(z_3*u*S_G - xi_G*theta_G)                                           (72)

The fuzzy bases are evaluated at the observer estimates: ``S_2(xhat_1, xhat_2)``, ``S_3(xhat_1, xhat_2,
xhat_5)``, ``S_G(xhat_1)``.
"""

from __future__ import annotations

from . import command_filter, fuzzy, ppf
from .observer import observer_rhs, serial_parallel_rhs
from .params import ControllerGains

# named indices of the flat state vector
XH = slice(0, 3)  #: observer (29): xhat_1, xhat_2, xhat_5
XHH = slice(3, 6)  #: serial-parallel model (35)
F1 = 6  #: command filter fed by alpha_1: xi_1, xi_2 at 6, 7
F2 = 8  #: command filter fed by alpha_2: xi_1, xi_2 at 8, 9
MU2, MU3 = 10, 11
TH2 = slice(12, 21)  #: theta_2, 9 rules on (xhat_1, xhat_2)
TH3 = slice(21, 48)  #: theta_3, 27 rules on (xhat_1, xhat_2, xhat_5)
THG = slice(48, 51)  #: theta_G, 3 rules on xhat_1
N_STATES = 51


class Law:
    """Every algebraic signal of the proposed controller at one (state, measurement, time)."""

    __slots__ = (
        "u",
        "e1",
        "lam",
        "alpha1",
        "alpha2",
        "e2",
        "e3",
        "z2",
        "z3",
        "xt1",
        "S2",
        "S3",
        "SG",
        "f2",
        "f3",
        "ghat",
        "violated",
        "guarded",
    )

    def __init__(self, x, y1: float, t: float, g: ControllerGains):
        xh1, xh2, xh5 = x[0], x[1], x[2]
        lam, lamdot, _, _ = ppf.bound(t, g.lambda_0, g.lambda_inf, g.gamma)
        e1 = y1
        phi, self.violated = ppf.clamp_phi(e1 / lam, g.tau_min, g.tau_max, g.ppf_margin)
        z1 = ppf.transform(phi, g.tau_min, g.tau_max) - g.ppf_offset
        beta = ppf.dz_dphi(phi, g.tau_min, g.tau_max)[0] / lam
        alpha1 = -g.k1 * z1 / beta + e1 * lamdot / lam

        n1 = fuzzy.normalized(xh1, g.s_x1)
        n2 = fuzzy.normalized(xh2, g.s_x2)
        n5 = fuzzy.normalized(xh5, g.s_x5)
        S2 = fuzzy.extend(list(n1), n2)
        S3 = fuzzy.extend(S2, n5)
        f2 = fuzzy.dot(x[TH2], S2)
        f3 = fuzzy.dot(x[TH3], S3)
        gG = fuzzy.dot(x[THG], n1)
        floor = g.guard_fraction * g.g3_nominal
        self.guarded = gG < floor
        ghat = floor if self.guarded else gG

        xt1 = y1 - xh1
        x2c, x2c_dot = command_filter.outputs(x[F1], x[F1 + 1], g.rho_m)
        x3c, x3c_dot = command_filter.outputs(x[F2], x[F2 + 1], g.rho_m)
        e2 = xh2 - x2c
        alpha2 = -beta * z1 - f2 - g.k2 * e2 - g.a2 * xt1 + x2c_dot
        e3 = xh5 - x3c
        self.u = (-f3 - g.a3 * xt1 + x3c_dot - g.k3 * e3 - e2) / ghat
        self.e1, self.lam, self.alpha1, self.alpha2 = e1, lam, alpha1, alpha2
        self.e2, self.e3, self.z2, self.z3 = e2, e3, e2 - x[MU2], e3 - x[MU3]
        self.xt1, self.S2, self.S3, self.SG = xt1, S2, S3, n1
        self.f2, self.f3, self.ghat = f2, f3, ghat


def initial_state(y1: float, t: float, g: ControllerGains) -> list[float]:
    """Observer at ``(y(0), 0, 0)``, filters at ``alpha(0)``, ``theta_2 = theta_3 = 0``, ``theta_G = g3_nominal``."""
    x = [0.0] * N_STATES
    x[0] = x[3] = y1
    x[THG] = [g.g3_nominal] * 3
    law = Law(x, y1, t, g)
    x[F1] = law.alpha1
    law = Law(x, y1, t, g)
    x[F2] = law.alpha2
    return x


def rhs(t: float, x, y, g: ControllerGains) -> list[float]:
    """Derivative of the flat controller state with the measurement ``y`` held."""
    return derivatives(x, Law(x, y[0], t, g), g)


def derivatives(x, law: Law, g: ControllerGains) -> list[float]:
    """Derivative of the flat controller state, given its algebraic signals ``law``."""
    xh, xhh = x[XH], x[XHH]
    gu = law.ghat * law.u
    dxh = observer_rhs(xh, law.xt1, law.f2, law.f3, gu, (g.a1, g.a2, g.a3))
    dxhh = serial_parallel_rhs(xh, xhh, law.f2, law.f3, gu, (g.varpi1, g.varpi2, g.varpi3))
    df1 = command_filter.rhs(x[F1], x[F1 + 1], law.alpha1, g.rho_m, g.o_m)
    df2 = command_filter.rhs(x[F2], x[F2 + 1], law.alpha2, g.rho_m, g.o_m)
    x3c = x[F2]
    dmu2 = -g.k2 * x[MU2] + x[MU3] + (x3c - law.alpha2)
    dmu3 = -g.k3 * x[MU3] - x[MU2]
    nu2, nu3 = xh[1] - xhh[1], xh[2] - xhh[2]
    w2, w3, wG = g.omega2, g.omega3, g.omegaG
    c2 = law.z2 + nu2 / g.varsigma2
    c3 = law.z3 + nu3 / g.varsigma3
    cG = law.z3 * law.u
    dth2 = [w2 * (c2 * s - g.varsigma2 * th) for s, th in zip(law.S2, x[TH2])]
    dth3 = [w3 * (c3 * s - g.varsigma3 * th) for s, th in zip(law.S3, x[TH3])]
    dthG = [wG * (cG * s - g.varsigmaG * th) for s, th in zip(law.SG, x[THG])]
    return [*dxh, *dxhh, *df1, *df2, dmu2, dmu3, *dth2, *dth3, *dthG]
