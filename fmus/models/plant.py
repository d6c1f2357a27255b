"""Quarter car with a thermodynamic air bellow: eq. (11) of the paper, read as pneucosim's docs/model.md fixes it.

States ``x = [z_s, zdot_s, z_u, zdot_u, P]``: body and wheel displacement from the nominal static ride
height [m], their velocities [m/s] and the absolute bellow pressure [Pa]. Inputs ``u = [mdot, z_r, zdot_r]``:
air mass flow into the bellow [kg/s] and road height [m] and its rate [m/s].

    L      = z_as0 + z_s - z_u                      bellow height [m]
    Pdot   = kappa*(R*T*mdot - P*A_as*(zdot_s - zdot_u)) / (A_as*L)       adiabatic chamber
    m_s(t)*zddot_s = (P - P_atm)*A_as - F_s - m_s(t)*g
    m_u   *zddot_u = -(P - P_atm)*A_as + F_s - F_t + m_s0*g

With ``x5 = (P - P_atm)*A_as/m_s`` this is the paper's (11) with ``d2 = -g`` (see docs/model.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from ..numerics import native
from ..numerics.integrators import rk4, substeps
from ..numerics.validation import ParameterError, StateError, check_fields, param, require

#: state names, in order
STATES = ("z_s", "zdot_s", "z_u", "zdot_u", "P")
#: output names, in order (``outputs`` returns them in this order)
OUTPUTS = STATES + ("zddot_s", "x5", "F_air", "F_t", "RSD", "RTF", "m_s", "L")

Z_S, ZDOT_S, Z_U, ZDOT_U, P_ = range(5)

PRESSURE_INIT = ("adiabatic", "equilibrium", "absolute")


@dataclass(frozen=True)
class PlantParams:
    """Table 1 of the paper plus the constants docs/model.md adds. SI units."""

    m_s0: float = param(550.0, "nominal sprung mass [kg]")
    dm_s: float = param(100.0, "amplitude of the sprung-mass variation m_s0 + dm_s*sin(omega_m*t) [kg]")
    omega_m: float = param(math.pi, "angular frequency of the sprung-mass variation [rad/s]")
    m_u: float = param(60.0, "unsprung mass [kg]")
    k_s: float = param(18000.0, "coil spring stiffness [N/m]")
    c_a: float = param(2600.0, "suspension damping [N s/m]")
    k_st: float = param(145000.0, "tire stiffness [N/m]")
    c_at: float = param(1200.0, "tire damping [N s/m]")
    z_M: float = param(0.04, "maximum suspension deflection, normalises RSD [m]")
    z_as0: float = param(0.18, "bellow height at the nominal ride height [m]")
    A_as: float = param(0.0047, "bellow effective area [m^2]")
    R: float = param(287.5, "gas constant of air [J/(kg K)]")
    kappa: float = param(1.4, "ratio of specific heats [-]")
    T: float = param(293.15, "air (supply) temperature [K]")
    g: float = param(9.81, "gravity [m/s^2]")
    P_atm: float = param(101325.0, "ambient pressure [Pa]")
    z_s_init: float = param(0.05, "initial body displacement [m]")
    zdot_s_init: float = param(0.0, "initial body velocity [m/s]")
    z_u_init: float = param(0.0, "initial wheel displacement [m]")
    zdot_u_init: float = param(0.0, "initial wheel velocity [m/s]")
    pressure_init: str = param(
        "adiabatic",
        '"adiabatic" (equilibrium air mass at the initial height), "equilibrium" (P_eq) or "absolute" (P_init)',
    )
    P_init: float = param(1.0e5, 'initial absolute pressure when pressure_init = "absolute" [Pa]')
    max_internal_step: float = param(2.5e-4, "largest RK4 sub-step inside one communication step [s]")

    #: field -> rule (validation.check_fields), read by the C layout generator too (fmus/wrappers/layout.py)
    RULES: ClassVar[dict] = {
        "m_s0": ("pos",),
        "dm_s": ("nonneg",),
        "omega_m": ("nonneg",),
        "m_u": ("pos",),
        "k_s": ("nonneg",),
        "c_a": ("nonneg",),
        "k_st": ("pos",),
        "c_at": ("nonneg",),
        "z_M": ("pos",),
        "z_as0": ("pos",),
        "A_as": ("pos",),
        "R": ("pos",),
        "kappa": ("range", 1.0, 2.0),
        "T": ("pos",),
        "g": ("nonneg",),
        "P_atm": ("pos",),
        "z_s_init": ("finite",),
        "zdot_s_init": ("finite",),
        "z_u_init": ("finite",),
        "zdot_u_init": ("finite",),
        "pressure_init": ("choice", PRESSURE_INIT),
        "P_init": ("pos",),
        "max_internal_step": ("open", 0.0, 1.0),
    }

    def __post_init__(self):
        check_fields(self, self.RULES)
        problems = []
        require(
            problems,
            self.dm_s < self.m_s0,
            f"PlantParams.dm_s = {self.dm_s!r}: must be < m_s0 = {self.m_s0!r} (the mass must stay positive)",
        )
        require(
            problems,
            self.z_as0 + self.z_s_init - self.z_u_init > 0,
            f"PlantParams.z_s_init = {self.z_s_init!r}, z_u_init = {self.z_u_init!r}: the initial bellow "
            f"height z_as0 + z_s_init - z_u_init must be > 0",
        )
        if problems:
            raise ParameterError(problems)

    @property
    def P_eq(self) -> float:
        """Absolute bellow pressure that carries the nominal body at ride height [Pa]."""
        return self.P_atm + self.m_s0 * self.g / self.A_as


def sprung_mass(t: float, p: PlantParams) -> float:
    """Time-varying sprung mass of Table 1 [kg]."""
    return p.m_s0 + p.dm_s * math.sin(p.omega_m * t)


def initial_state(p: PlantParams) -> list[float]:
    """Initial state: the paper's z_s(0), zero velocities, and the bellow pressure ``pressure_init`` asks for.

    "adiabatic": the equilibrium air mass, valve shut, compressed or expanded to the initial bellow height:
    ``P(0) = P_eq*(z_as0/L(0))**kappa``. "equilibrium": ``P_eq``. "absolute": ``P_init`` (the paper's
    literal ``x5(0) = 1e5 Pa`` is ``P_init = 1e5``, an empty bellow).
    """
    L0 = p.z_as0 + p.z_s_init - p.z_u_init
    if p.pressure_init == "adiabatic":
        P0 = p.P_eq * (p.z_as0 / L0) ** p.kappa
    elif p.pressure_init == "equilibrium":
        P0 = p.P_eq
    else:
        P0 = p.P_init
    return [p.z_s_init, p.zdot_s_init, p.z_u_init, p.zdot_u_init, P0]


def check_state(t: float, x, p: PlantParams) -> None:
    """Raise ``StateError`` if the bellow collapsed or the pressure left (0, inf); the message gives t and x."""
    L = p.z_as0 + x[Z_S] - x[Z_U]
    P = x[P_]
    if not L > 0.0:
        raise StateError(
            f"bellow collapsed at t = {t:.6g} s: L = {L:.6g} m <= 0 (z_s = {x[Z_S]:.6g} m, "
            f"z_u = {x[Z_U]:.6g} m)",
            "bellow_collapse",
        )
    if not (P > 0.0 and math.isfinite(P)):
        raise StateError(
            f"bellow pressure out of range at t = {t:.6g} s: P = {P!r} Pa (must be in (0, inf)); "
            f"state = {[float(v) for v in x]}",
            "pressure_out_of_range",
        )
    for name, v in zip(STATES, x):
        if not math.isfinite(v):
            raise StateError(f"state {name} = {v!r} is not finite at t = {t:.6g} s", "non_finite_state")


def rhs(t: float, x, u, p: PlantParams) -> list[float]:
    """State derivative ``dx/dt`` [SI]; ``x`` = STATES, ``u`` = (mdot, z_r, zdot_r)."""
    z_s, v_s, z_u, v_u, P = x[0], x[1], x[2], x[3], x[4]
    mdot, z_r, zdot_r = u[0], u[1], u[2]
    L = p.z_as0 + z_s - z_u
    if not L > 0.0:
        check_state(t, x, p)
    m_s = p.m_s0 + p.dm_s * math.sin(p.omega_m * t)
    dv = v_s - v_u
    F_air = (P - p.P_atm) * p.A_as
    F_s = p.k_s * (z_s - z_u) + p.c_a * dv
    F_t = p.k_st * (z_u - z_r) + p.c_at * (v_u - zdot_r)
    a_s = (F_air - F_s) / m_s - p.g
    a_u = (F_s - F_air - F_t + p.m_s0 * p.g) / p.m_u
    Pdot = p.kappa * (p.R * p.T * mdot - P * p.A_as * dv) / (p.A_as * L)
    return [v_s, a_s, v_u, a_u, Pdot]


def outputs(t: float, x, u, p: PlantParams) -> list[float]:
    """Outputs in the order of ``OUTPUTS``: the states, body acceleration, x5, air and tire forces, RSD (23),
    RTF (24), the current sprung mass and the bellow height."""
    z_s, v_s, z_u, v_u, P = x[0], x[1], x[2], x[3], x[4]
    m_s = p.m_s0 + p.dm_s * math.sin(p.omega_m * t)
    F_air = (P - p.P_atm) * p.A_as
    F_s = p.k_s * (z_s - z_u) + p.c_a * (v_s - v_u)
    F_t = p.k_st * (z_u - u[1]) + p.c_at * (v_u - u[2])
    a_s = (F_air - F_s) / m_s - p.g
    return [
        z_s,
        v_s,
        z_u,
        v_u,
        P,
        a_s,
        F_air / m_s,
        F_air,
        F_t,
        (z_s - z_u) / p.z_M,
        F_t / ((m_s + p.m_u) * p.g),
        m_s,
        p.z_as0 + z_s - z_u,
    ]


class PythonPlant:
    """The plant's step in Python: the specification that the compiled kernel repeats."""

    def advance(self, t: float, x, dt: float, u, p: PlantParams) -> list[float]:
        """``integrators.rk4`` of ``rhs`` over ``dt`` [s] in sub-steps of at most ``p.max_internal_step``,
        then ``check_state``.

        C twin: ``pnc_plant_advance`` (fmus/numerics/native/kernels.c).
        """
        x_new = rk4(rhs, t, x, dt, substeps(dt, p.max_internal_step), u, p)
        check_state(t + dt, x_new, p)
        return x_new


class NativePlant:
    """The plant's step in the compiled kernel, with ``PythonPlant``'s bits. A step it cannot finish (the
    bellow collapsed inside a sub-step) is redone in Python, which raises with the full message."""

    def __init__(self, lib):
        self._advance, self._python = lib.pnc_plant_advance, PythonPlant()

    def advance(self, t: float, x, dt: float, u, p: PlantParams) -> list[float]:
        arr, xs = native.params_array(p, "plant"), native.doubles(x)
        if self._advance(arr, t, xs, dt, native.doubles(u)) != 0:
            return self._python.advance(t, x, dt, u, p)
        x_new = xs[:5]
        check_state(t + dt, x_new, p)
        return x_new


def advance(t: float, x, dt: float, u, p: PlantParams) -> list[float]:
    """Advance the plant over one communication step with inputs held; checks the state afterwards.

    On the backend chosen once for the process (``fmus.numerics.native.backend``): ``NativePlant`` where the kernels
    load, else ``PythonPlant``; the same bits either way."""
    return native.backend(PythonPlant, NativePlant).advance(t, x, dt, u, p)
