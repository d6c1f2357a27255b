"""Proportional valve / actuator: dead zone (6), smooth erf saturation (2), supply/exhaust flow factor.

    DZ(u)  = k_a*(u - q_a) if u >= q_a;  0 if -q_b < u < q_a;  k_b*(u + q_b) if u <= -q_b      (6)
    sat(v) = u_L * erf(sqrt(pi)*v/(2*u_L))                                                     (2)
    mdot   = sigma_sv(P, v) * q_as * v_spool,   tau*dv_spool/dt = sat(DZ(u)) - v_spool

``sigma_sv`` makes the flow physical: filling (v > 0) needs the supply pressure above P, exhausting (v < 0)
needs P above ambient; the flow fades linearly to zero within ``dP_fade`` of either limit. ``tau = 0``
(default) means no spool lag: ``v_spool = sat(DZ(u))``. The controller knows none of these numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from ..numerics.validation import ParameterError, check_fields, param, require

_SQRT_PI = math.sqrt(math.pi)

OUTPUTS = ("mdot", "u_applied", "u_dz")


@dataclass(frozen=True)
class ValveParams:
    """Valve parameters (docs/model.md's defaults; the paper gives none). SI units, voltages in V."""

    u_L: float = param(10.0, "saturation limit of the applied voltage [V]")
    k_a: float = param(1.0, "right slope of the dead zone [-]")
    k_b: float = param(0.9, "left slope of the dead zone [-]")
    q_a: float = param(0.5, "right dead-zone threshold [V]")
    q_b: float = param(0.4, "left dead-zone threshold [V]")
    q_as: float = param(0.02, "flow gain [kg/(s V)]")
    P_s: float = param(20.0e5, "absolute supply pressure [Pa]")
    P_atm: float = param(101325.0, "ambient (exhaust) pressure [Pa]")
    dP_fade: float = param(1.0e5, "pressure band over which the flow fades to zero at either limit [Pa]")
    tau: float = param(0.0, "spool time constant, 0 = no lag [s]")

    #: field -> rule (validation.check_fields), read by the C layout generator too (fmus/wrappers/layout.py)
    RULES: ClassVar[dict] = {
        "u_L": ("pos",),
        "k_a": ("pos",),
        "k_b": ("pos",),
        "q_a": ("nonneg",),
        "q_b": ("nonneg",),
        "q_as": ("nonneg",),
        "P_s": ("pos",),
        "P_atm": ("pos",),
        "dP_fade": ("pos",),
        "tau": ("nonneg",),
    }

    def __post_init__(self):
        check_fields(self, self.RULES)
        problems = []
        require(
            problems,
            self.P_s > self.P_atm,
            f"ValveParams.P_s = {self.P_s!r}: the supply pressure must exceed P_atm = {self.P_atm!r}",
        )
        if problems:
            raise ParameterError(problems)


def dead_zone(u: float, p: ValveParams) -> float:
    """Eq. (6): the unknown dead zone of the valve spool [V]."""
    if u >= p.q_a:
        return p.k_a * (u - p.q_a)
    if u <= -p.q_b:
        return p.k_b * (u + p.q_b)
    return 0.0


def saturation(v: float, u_L: float) -> float:
    """Eq. (2): smooth saturation with slope 1 at 0 and ``|sat| < u_L`` [V]."""
    return u_L * math.erf(_SQRT_PI * v / (2.0 * u_L))


def applied_voltage(u: float, p: ValveParams) -> float:
    """Voltage that reaches the spool: ``sat(DZ(u))`` [V]."""
    return saturation(dead_zone(u, p), p.u_L)


def flow_factor(v: float, P: float, p: ValveParams) -> float:
    """``sigma_sv`` in [0, 1]: filling fades as P nears the supply, exhausting as P nears ambient."""
    if v > 0.0:
        s = (p.P_s - P) / p.dP_fade
    elif v < 0.0:
        s = (P - p.P_atm) / p.dP_fade
    else:
        return 0.0
    return 0.0 if s <= 0.0 else (1.0 if s >= 1.0 else s)


def mass_flow(v_spool: float, P: float, p: ValveParams) -> float:
    """Air mass flow into the bellow [kg/s] for spool voltage ``v_spool`` [V] and bellow pressure ``P`` [Pa]."""
    return flow_factor(v_spool, P, p) * p.q_as * v_spool


def spool_rhs(v_spool: float, u: float, p: ValveParams) -> float:
    """``dv_spool/dt`` for ``tau > 0`` [V/s]."""
    return (applied_voltage(u, p) - v_spool) / p.tau


def advance_spool(v_spool: float, u: float, dt: float, p: ValveParams) -> float:
    """Exact solution of the first-order spool lag over ``dt`` with ``u`` held; ``tau = 0`` is no lag."""
    target = applied_voltage(u, p)
    if p.tau == 0.0:
        return target
    return target + (v_spool - target) * math.exp(-dt / p.tau)


def outputs(v_spool: float, u: float, P: float, p: ValveParams) -> list[float]:
    """``[mdot, u_applied, u_dz]`` for the current spool state and inputs (direct feedthrough when tau = 0)."""
    v = applied_voltage(u, p) if p.tau == 0.0 else v_spool
    return [mass_flow(v, P, p), v, dead_zone(u, p)]
