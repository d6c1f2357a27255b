"""A full-state LQR on the linearised plant: what this valve allows, as a row to measure the others against.

The plant (docs/model.md's equations, with ``x5 = (P - P_atm)*A_as/m_s0``) linearised at the nominal equilibrium
(ride height, nominal mass, valve shut: ``x5 = g``), the valve taken as a flow source
``mdot = q_as*v`` (``v`` the "flow voltage" after the dead zone and the saturation), the road as zero::

    d = (z_s, zdot_s, z_u, zdot_u, x5 - g)
    ddot_1 = d_2
    ddot_2 = (-k_s*(d_1 - d_3) - c_a*(d_2 - d_4))/m_s0 + d_5                      (the body acceleration)
    ddot_3 = d_4
    ddot_4 = (k_s*(d_1 - d_3) + c_a*(d_2 - d_4) - m_s0*d_5 - k_st*d_3 - c_at*d_4)/m_u
    ddot_5 = -kappa*(g + P_atm*A_as/m_s0)/z_as0*(d_2 - d_4) + g3*v,  g3 = kappa*R*T*q_as/(m_s0*z_as0)

and one state of its own, ``d_6 = int z_s dt`` (integral action: the sprung mass changes, and without it
the body would settle where the mass puts it). ``design`` minimises
``J = int (a/a_ref)^2 + (z_s/z_ref)^2 + (zdot_s/zdot_ref)^2 + (z_u/zu_ref)^2 + (d_6/i_ref)^2
+ (v/v_ref)^2 dt`` (Bryson's rule: each term scaled by what is acceptable) with scipy's Riccati solver; the controller FMU carries the resulting gains as
parameters (``lqr_k1..6``), so it needs neither scipy nor numpy. The law inverts the valve it is told
about (``valve_*``: dead zone and erf saturation) and clips at the largest flow the valve gives at its
``+-u_L`` command, so the command stays within ``+-u_L``.
"""

from __future__ import annotations

import math

from .params import ControllerGains

#: Bryson's-rule scales of ``design``: acceptable body acceleration [m/s^2], body travel [m], body velocity
#: [m/s], wheel travel [m], the integral of the body travel [m s], flow voltage [V]; ``math.inf`` leaves a
#: term out. Only their ratios matter (scaling every one alike scales ``J``, not its minimiser)
WEIGHTS = {
    "a_ref": 1.0,
    "z_ref": 0.009,
    "zdot_ref": math.inf,
    "zu_ref": math.inf,
    "i_ref": 10.0,
    "v_ref": 11.0,
}
#: the LQR's own state: the integral of z_s
N_STATES = 1
#: Newton iterations of the erf inverse (from the flow voltage itself: monotone, converged well before)
NEWTON = 12


def _sat(w: float, u_L: float) -> float:
    """The valve's saturation (2), as ``fmus/models/valve.py`` computes it."""
    return u_L * math.erf(math.sqrt(math.pi) * w / (2.0 * u_L))


def _sat_inverse(v: float, u_L: float) -> float:
    """``w`` with ``_sat(w) = v`` for ``|v| < u_L``: Newton from ``w = v`` (the erf is concave on the side
    of the root Newton starts from, so it approaches monotonically); ``d sat/dw = exp(-(c*w)^2)``."""
    c = math.sqrt(math.pi) / (2.0 * u_L)
    w = v
    for _ in range(NEWTON):
        cw = c * w
        w = w - (u_L * math.erf(cw) - v) / math.exp(-(cw * cw))
    return w


def valve_inverse(v: float, g: ControllerGains) -> float:
    """The command [V] that makes the valve deliver the flow voltage ``v``, clipped at what ``+-u_L`` gives."""
    u_L = g.valve_u_L
    if v > 0.0:
        v = min(v, _sat(g.valve_k_a * (u_L - g.valve_q_a), u_L))
        u = _sat_inverse(v, u_L) / g.valve_k_a + g.valve_q_a
    elif v < 0.0:
        v = max(v, -_sat(g.valve_k_b * (u_L - g.valve_q_b), u_L))
        u = _sat_inverse(v, u_L) / g.valve_k_b - g.valve_q_b
    else:
        return 0.0
    return min(max(u, -u_L), u_L)


def law(x, y, g: ControllerGains) -> float:
    """The LQR command [V] for its state ``x`` and the measurement ``y = (z_s, zdot_s, z_u, zdot_u, x5)``."""
    v = (
        g.lqr_k1 * y[0]
        + g.lqr_k2 * y[1]
        + g.lqr_k3 * y[2]
        + g.lqr_k4 * y[3]
        + g.lqr_k5 * (y[4] - g.g)
        + g.lqr_k6 * x[0]
    )
    return valve_inverse(v, g)


def rhs(t: float, x, y, g: ControllerGains) -> list[float]:
    """``d/dt int z_s dt``."""
    return [y[0]]


def linearised(g: ControllerGains):
    """``(A, B, c_a)`` of the linearised plant above (without ``d_6``): ``ddot = A d + B v``, body
    acceleration ``c_a . d``."""
    import numpy as np  # lazy: the controller FMU bundles this module and ships without numpy

    m, mu = g.m_s0, g.m_u
    acc = [-g.k_s / m, -g.c_a / m, g.k_s / m, g.c_a / m, 1.0]
    c5 = g.kappa * (g.g + g.P_atm * g.A_as / m) / g.z_as0
    A = np.array(
        [
            [0.0, 1.0, 0.0, 0.0, 0.0],
            acc,
            [0.0, 0.0, 0.0, 1.0, 0.0],
            [g.k_s / mu, g.c_a / mu, -(g.k_s + g.k_st) / mu, -(g.c_a + g.c_at) / mu, -m / mu],
            [0.0, -c5, 0.0, c5, 0.0],
        ]
    )
    B = np.array([[0.0], [0.0], [0.0], [0.0], [g.g3_nominal]])
    return A, B, np.array(acc)


def design(g: ControllerGains | None = None, weights: dict = WEIGHTS) -> tuple:
    """The gains ``(lqr_k1, ..., lqr_k6)`` minimising ``J`` for ``weights`` (``g``: the nominal model, default
    the defaults; ``weights``: those of ``WEIGHTS`` to change): ``v = k . d`` (``k = -K``)."""
    import numpy as np  # lazy: as in linearised
    from scipy.linalg import solve_continuous_are  # lazy: scipy only when LQR gains are designed

    g = g if g is not None else ControllerGains()
    weights = {**WEIGHTS, **weights}
    A5, B5, acc5 = linearised(g)
    A = np.zeros((6, 6))
    A[:5, :5], A[5, 0] = A5, 1.0
    B, acc = np.vstack([B5, [[0.0]]]), np.append(acc5, 0.0)
    Q = np.outer(acc, acc) / weights["a_ref"] ** 2
    Q[0, 0] += 1.0 / weights["z_ref"] ** 2
    Q[1, 1] += 1.0 / weights["zdot_ref"] ** 2
    Q[2, 2] += 1.0 / weights["zu_ref"] ** 2
    Q[5, 5] += 1.0 / weights["i_ref"] ** 2
    R = np.array([[1.0 / weights["v_ref"] ** 2]])
    X = solve_continuous_are(A, B, Q, R)
    K = np.linalg.solve(R, B.T @ X)[0]
    return tuple(float(-k) for k in K)
