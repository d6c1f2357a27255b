"""Controller gains: Table 2 of the paper, the PPF constants of Section IV, fuzzy sets and nominal model.

Readings of docs/model.md: Table 2's ``varsigma`` row is both ``varsigma_i`` in (59)/(71) and the leakage
``xi_i``; the proposed design's "sigma_m = 0.5" is its command-filter damping ``o_m``. Table 2 gives Back-CFC
a damping of its own, ``o_m = 0``: the parameter ``o_m_cfc``, so that every variant's Table 2 values are the
defaults of the component itself (the FMU alone, ``variant = "back_cfc"``, is Table 2's Back-CFC).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from ..fmus.numerics.validation import ParameterError, check_fields, param, require

VARIANTS = ("proposed", "passive", "backstepping", "back_cfc", "back_ppf", "lqr")
#: where the full-state laws take x5 from: the bellow pressure with the nominal mass, or the plant's x5
X5_SOURCES = ("pressure", "plant")


@dataclass(frozen=True)
class ControllerGains:
    """All gains of every variant; defaults are Table 2 and Section IV of the paper."""

    variant: str = param(
        "proposed", 'controller: "proposed", "passive", "backstepping", "back_cfc", "back_ppf" or "lqr"'
    )
    k1: float = param(30.0, "step-1 gain k_1 [1/s]")
    k2: float = param(40.0, "step-2 gain k_2 [1/s]")
    k3: float = param(20.0, "step-3 gain k_3 [1/s]")
    a1: float = param(10.0, "observer gain a_1, eq. (29) [1/s]")
    a2: float = param(20.0, "observer gain a_2, eq. (29) [1/s^2]")
    a3: float = param(40.0, "observer gain a_3, eq. (29) [1/s^3]")
    varpi1: float = param(5.0, "serial-parallel gain varpi_1, eq. (35) [1/s]")
    varpi2: float = param(5.0, "serial-parallel gain varpi_2, eq. (35) [1/s]")
    varpi3: float = param(5.0, "serial-parallel gain varpi_3, eq. (35) [1/s]")
    rho_m: float = param(300.0, "command filter bandwidth rho_m, eq. (19) [rad/s]")
    o_m: float = param(
        0.5, "command filter damping o_m, eq. (19), of the proposed controller (Table 2's sigma_m) [-]"
    )
    o_m_cfc: float = param(
        0.0, "command filter damping o_m, eq. (19), of Back-CFC (Table 2: 0, undamped) [-]"
    )
    varsigma2: float = param(0.3, "varsigma_2 in (59), also the leakage xi_2 [-]")
    varsigma3: float = param(0.2, "varsigma_3 in (71), also the leakage xi_3 [-]")
    varsigmaG: float = param(0.6, "leakage xi_G in (72) [-]")
    omega2: float = param(0.5, "adaptation rate omega_2, eq. (59) [-]")
    omega3: float = param(0.4, "adaptation rate omega_3, eq. (71) [-]")
    omegaG: float = param(0.3, "adaptation rate omega_G, eq. (72) [-]")
    lambda_0: float = param(0.058, "PPF initial bound lambda_0, eq. (39) [m]")
    lambda_inf: float = param(0.0058, "PPF final bound lambda_inf, eq. (39) [m]")
    gamma: float = param(2.2, "PPF convergence rate gamma, eq. (39) [1/s]")
    tau_min: float = param(0.98, "PPF lower factor tau_min, eq. (40) [-]")
    tau_max: float = param(0.98, "PPF upper factor tau_max, eq. (40) [-]")
    s_x1: float = param(0.05, "fuzzy set spread (centre offset and width) for xhat_1 [m]")
    s_x2: float = param(0.5, "fuzzy set spread for xhat_2 [m/s]")
    s_x5: float = param(5.0, "fuzzy set spread for xhat_5 [m/s^2]")
    guard_fraction: float = param(0.1, "lower guard on theta_G^T S_G as a fraction of the nominal g_3 [-]")
    ppf_margin: float = param(1e-6, "distance kept from the PPF bounds when e_1 breaks them (counted) [-]")
    m_s0: float = param(550.0, "nominal sprung mass of the design model [kg]")
    m_u: float = param(60.0, "nominal unsprung mass of the design model [kg]")
    k_s: float = param(18000.0, "nominal spring stiffness of the design model [N/m]")
    c_a: float = param(2600.0, "nominal suspension damping of the design model [N s/m]")
    k_st: float = param(145000.0, "nominal tire stiffness of the design model [N/m]")
    c_at: float = param(1200.0, "nominal tire damping of the design model [N s/m]")
    z_as0: float = param(0.18, "nominal bellow height of the design model [m]")
    kappa: float = param(1.4, "ratio of specific heats of the design model [-]")
    R: float = param(287.5, "gas constant of the design model [J/(kg K)]")
    T: float = param(293.15, "air temperature of the design model [K]")
    q_as: float = param(0.02, "nominal valve flow gain of the design model [kg/(s V)]")
    g: float = param(9.81, "gravity known to the full-state baselines (d_2 = -g) [m/s^2]")
    P_atm: float = param(101325.0, "atmospheric pressure, to form x5 from the bellow pressure [Pa]")
    A_as: float = param(0.0047, "nominal bellow area, to form x5 from the bellow pressure [m^2]")
    # the LQR baseline (controller/lqr.py): state feedback on the deviation from the nominal equilibrium,
    # gains from lqr.design() with its default weights (a test keeps them equal)
    lqr_k1: float = param(-899.952451435388, "LQR gain on z_s [V/m]")
    lqr_k2: float = param(-118.55903708861945, "LQR gain on zdot_s [V s/m]")
    lqr_k3: float = param(141.52576322534668, "LQR gain on z_u [V/m]")
    lqr_k4: float = param(-44.06291661263773, "LQR gain on zdot_u [V s/m]")
    lqr_k5: float = param(-9.851806252028585, "LQR gain on x5 - g [V s^2/m]")
    lqr_k6: float = param(-1.1000000000001173, "LQR gain on the integral of z_s [V/(m s)]")
    # the valve as the LQR inverts it (defaults: the valve FMU's); the other laws know none of this
    valve_u_L: float = param(10.0, "LQR and end stop: the valve's saturation u_L, where they clip [V]")
    valve_k_a: float = param(1.0, "LQR: the valve's dead-zone slope k_a [-]")
    valve_k_b: float = param(0.9, "LQR: the valve's dead-zone slope k_b [-]")
    valve_q_a: float = param(0.5, "LQR: the valve's dead-zone edge q_a [V]")
    valve_q_b: float = param(0.4, "LQR: the valve's dead-zone edge q_b [V]")
    max_internal_step: float = param(2.5e-4, "largest RK4 sub-step of the controller ODEs [s]")
    # the end-stop supervisor over every variant's command (controller/endstop.py); off by default
    endstop_bump: float = param(
        0.0, "end stop: predicted compression beyond which the valve fills (0: off) [m]"
    )
    endstop_rebound: float = param(
        0.0, "end stop: predicted extension beyond which the valve vents (0: off) [m]"
    )
    endstop_horizon: float = param(0.03, "end stop: how far ahead the travel is predicted [s]")
    endstop_gain: float = param(1000.0, "end stop: command per metre of predicted excess [V/m]")
    x5_source: str = param(
        "pressure",
        'x5 of the full-state laws: "pressure" = (P - P_atm)*A_as/m_s0 from the measured bellow pressure '
        '(the nominal mass: the default), "plant" = the plant\'s x5 (formed with the true mass)',
    )

    _POSITIVE: ClassVar[tuple] = (
        "k1",
        "k2",
        "k3",
        "a1",
        "a2",
        "a3",
        "rho_m",
        "varsigma2",
        "varsigma3",
        "lambda_0",
        "lambda_inf",
        "gamma",
        "tau_min",
        "tau_max",
        "s_x1",
        "s_x2",
        "s_x5",
        "guard_fraction",
        "ppf_margin",
        "m_s0",
        "m_u",
        "z_as0",
        "R",
        "T",
        "q_as",
        "A_as",
        "valve_u_L",
        "valve_k_a",
        "valve_k_b",
    )
    _NONNEG: ClassVar[tuple] = (
        "varpi1",
        "varpi2",
        "varpi3",
        "varsigmaG",
        "omega2",
        "omega3",
        "omegaG",
        "k_s",
        "c_a",
        "k_st",
        "c_at",
        "g",
        "P_atm",
        "valve_q_a",
        "valve_q_b",
        "endstop_bump",
        "endstop_rebound",
        "endstop_horizon",
        "endstop_gain",
    )
    #: field -> rule (validation.check_fields), read by the C layout generator too (fmus/wrappers/layout.py)
    RULES: ClassVar[dict] = {
        **{name: ("pos",) for name in _POSITIVE},
        **{name: ("nonneg",) for name in _NONNEG},
        "variant": ("choice", VARIANTS),
        "x5_source": ("choice", X5_SOURCES),
        "o_m": ("range", 0.0, 1.0),
        "o_m_cfc": ("range", 0.0, 1.0),
        "kappa": ("range", 1.0, 2.0),
        "max_internal_step": ("open", 0.0, 1.0),
    }

    def __post_init__(self):
        check_fields(self, self.RULES)
        problems = []
        require(
            problems,
            self.lambda_inf < self.lambda_0,
            f"ControllerGains.lambda_inf = {self.lambda_inf!r}: must be < lambda_0 = {self.lambda_0!r}",
        )
        require(
            problems,
            self.a1 * self.a2 > self.a3,
            f"ControllerGains.a3 = {self.a3!r}: the observer (29) needs a1*a2 > a3 (Hurwitz A), "
            f"a1*a2 = {self.a1 * self.a2!r}",
        )
        require(
            problems,
            self.guard_fraction < 1.0,
            f"ControllerGains.guard_fraction = {self.guard_fraction!r}: must be < 1",
        )
        if problems:
            raise ParameterError(problems)

    @property
    def g3_nominal(self) -> float:
        """Nominal input gain ``kappa*R*T*q_as/(m_s0*z_as0)`` of (12) at ride height [m/(s^2 V s)]."""
        return self.kappa * self.R * self.T * self.q_as / (self.m_s0 * self.z_as0)

    @property
    def ppf_offset(self) -> float:
        """``0.5*ln(tau_min/tau_max)`` of (44)."""
        return 0.5 * math.log(self.tau_min / self.tau_max)

    @property
    def x5_from_pressure(self) -> float:
        """1.0 where x5 is formed from the bellow pressure, 0.0 where the plant's is used (for the kernels)."""
        return 1.0 if self.x5_source == "pressure" else 0.0
