"""The LQR baseline: its gains are its design procedure's, it inverts the valve it is told about, it
stabilises the linearised plant; and the full-state laws' x5 comes from where ``x5_source`` says."""

from __future__ import annotations

import numpy as np
import pytest
from pneucosim import controller as ctl
from pneucosim.controller import lqr
from pneucosim.fmus.models import valve


def test_the_default_gains_are_the_design_procedures():
    g = ctl.ControllerGains(variant="lqr")
    got = [getattr(g, f"lqr_k{i}") for i in range(1, 7)]
    assert got == pytest.approx(lqr.design(g, lqr.WEIGHTS), rel=1e-9)


def test_the_design_stabilises_the_linearised_plant_with_its_integral():
    g = ctl.ControllerGains(variant="lqr")
    A5, B5, _ = lqr.linearised(g)
    A = np.zeros((6, 6))
    A[:5, :5], A[5, 0] = A5, 1.0
    B = np.vstack([B5, [[0.0]]])
    k = np.array([getattr(g, f"lqr_k{i}") for i in range(1, 7)])
    assert np.max(np.linalg.eigvals(A + B @ k[None, :]).real) < 0.0
    # the open loop has the air spring's free integrator (a pole at 0) that the feedback removes
    assert np.min(np.abs(np.linalg.eigvals(A5))) < 1e-9


def test_the_linearisation_is_the_plants_slope_at_the_equilibrium():
    """Central differences of the plant's right-hand side (nominal mass, x5 from the pressure) at rest."""
    from pneucosim.fmus.models import plant

    g, p = ctl.ControllerGains(variant="lqr"), plant.PlantParams(dm_s=0.0)
    A, B, _ = lqr.linearised(g)
    P_eq = g.P_atm + g.m_s0 * g.g / g.A_as

    def f(d, v):  # the plant in the coordinates d = (z_s, zdot_s, z_u, zdot_u, x5 - g)
        P = P_eq + d[4] * g.m_s0 / g.A_as
        dx = plant.rhs(0.0, [d[0], d[1], d[2], d[3], P], (g.q_as * v, 0.0, 0.0), p)
        return np.array([*dx[:4], dx[4] * g.A_as / g.m_s0])

    eps = [1e-6, 1e-5, 1e-6, 1e-5, 1e-3]
    for j in range(5):
        d = np.zeros(5)
        d[j] = eps[j]
        col = (f(d, 0.0) - f(-d, 0.0)) / (2 * eps[j])
        assert col == pytest.approx(A[:, j], rel=1e-6, abs=1e-6), j
    assert (f(np.zeros(5), 1e-3) - f(np.zeros(5), -1e-3)) / 2e-3 == pytest.approx(B[:, 0], rel=1e-6)


@pytest.mark.parametrize("v", [-7.0, -3.3, -0.2, 1e-3, 0.4, 2.5, 6.9, 7.6])
def test_the_command_makes_the_valve_deliver_the_flow_voltage(v):
    g, vp = ctl.ControllerGains(variant="lqr"), valve.ValveParams()
    u = lqr.valve_inverse(v, g)
    assert valve.applied_voltage(u, vp) == pytest.approx(v, rel=1e-12)


@pytest.mark.parametrize("v", [8.0, 1e3, -7.5, -1e6])
def test_beyond_what_the_valve_gives_the_command_is_clipped_at_its_limit(v):
    g = ctl.ControllerGains(variant="lqr")
    u = lqr.valve_inverse(v, g)
    assert abs(u) <= g.valve_u_L and abs(u) == pytest.approx(g.valve_u_L, rel=1e-12)
    assert np.sign(u) == np.sign(v)


def test_x5_comes_from_the_pressure_with_the_nominal_mass_or_from_the_plant():
    inputs = (0.01, 0.1, 0.002, -0.3, 12.3, 1.3e6)
    g = ctl.ControllerGains(variant="backstepping")
    y = ctl.measurement(inputs, g)
    assert y[:4] == inputs[:4] and y[4] == (1.3e6 - 101325.0) * 0.0047 / 550.0
    assert ctl.measurement(inputs, ctl.ControllerGains(x5_source="plant")) == inputs[:5]
