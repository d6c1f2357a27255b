"""Physics of the quarter car against analytic and limit cases (no FMI)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from pneucosim.fmus.models import plant, valve
from pneucosim.fmus.numerics.validation import ParameterError, StateError

H = 1e-3


def _run(p, t_end, u_of_t):
    """Step the pure plant like a master would: inputs held over each 1 ms step."""
    x = plant.initial_state(p)
    n = round(t_end / H)
    xs = [x]
    for k in range(n):
        t = k * H
        x = plant.advance(t, x, H, u_of_t(t, x), p)
        xs.append(x)
    return np.array(xs)


def test_static_equilibrium_no_motion_over_10s():
    p = plant.PlantParams(dm_s=0.0, z_s_init=0.0, pressure_init="equilibrium")
    xs = _run(p, 10.0, lambda t, x: (0.0, 0.0, 0.0))
    # F_air = m_s0*g holds to the last bit only; 1e-9 m over 10 s is far below any physical effect
    assert np.max(np.abs(xs[:, [0, 1, 2, 3]])) < 1e-9
    assert_allclose(xs[:, 4], p.P_eq, rtol=1e-12)


def test_adiabatic_invariant_valve_shut():
    p = plant.PlantParams()
    road = lambda t, x: (
        0.0,
        0.02 * math.sin(2 * math.pi * t),
        0.02 * 2 * math.pi * math.cos(2 * math.pi * t),
    )
    xs = _run(p, 10.0, road)
    L = p.z_as0 + xs[:, 0] - xs[:, 2]
    inv = xs[:, 4] * (p.A_as * L) ** p.kappa
    assert_allclose(inv, inv[0], rtol=1e-9)


def _transmissibility(p, w):
    """|z_s/z_r| and phase of the passive car linearised about ride height (valve shut, adiabatic bellow)."""
    k_p = p.kappa * p.P_eq * p.A_as / p.z_as0  # air spring rate dF_air/d(z_u - z_s) [N/m]
    k = p.k_s + k_p
    M = np.diag([p.m_s0, p.m_u])
    C = np.array([[p.c_a, -p.c_a], [-p.c_a, p.c_a + p.c_at]])
    K = np.array([[k, -k], [-k, k + p.k_st]])
    F = np.array([0.0, p.k_st + 1j * w * p.c_at])
    Z = np.linalg.solve(-(w**2) * M + 1j * w * C + K, F)
    return Z[0]


def test_passive_sine_matches_linear_transmissibility():
    p = plant.PlantParams(dm_s=0.0, z_s_init=0.0, pressure_init="equilibrium")
    w = 2 * math.pi
    a = 0.02
    xs = _run(p, 20.0, lambda t, x: (0.0, a * math.sin(w * t), a * w * math.cos(w * t)))
    t = np.arange(len(xs)) * H
    tail = t >= 15.0
    A = np.column_stack([np.sin(w * t[tail]), np.cos(w * t[tail]), np.ones(tail.sum())])
    coef, *_ = np.linalg.lstsq(A, xs[tail, 0], rcond=None)
    measured = complex(coef[0], coef[1])  # z_s = Im(Z e^{iwt}) for z_r = a sin(wt): Z = s + i c
    expected = a * _transmissibility(p, w)
    assert abs(measured) == pytest.approx(abs(expected), rel=0.02)
    assert math.degrees(abs(np.angle(measured) - np.angle(expected))) < 2.0


def test_mass_balance_isothermal_limit():
    """With kappa = 1 the chamber is isothermal and P*V/(R*T) is exactly the air mass: it must change by the
    integrated valve flow. (For kappa > 1 the model's P*V/(R*T) is not the air mass: the inflow heats the
    gas, which the model does not track, so this check is done in the isothermal limit.)"""
    p = plant.PlantParams(kappa=1.0, dm_s=0.0)
    vp = valve.ValveParams()
    x = plant.initial_state(p)
    total = 0.0
    for k in range(600):
        u_cmd = 4.0 if k < 300 else -4.0
        mdot = valve.outputs(0.0, u_cmd, x[4], vp)[0]
        total += mdot * H
        x_new = plant.advance(k * H, x, H, (mdot, 0.0, 0.0), p)
        x = x_new
    x0 = plant.initial_state(p)
    mass = lambda s: s[4] * p.A_as * (p.z_as0 + s[0] - s[2]) / (p.R * p.T)
    assert abs(total) > 1e-4  # the valve really moved air both ways
    assert_allclose(mass(x) - mass(x0), total, rtol=1e-9, atol=1e-15)


def test_initial_pressure_options():
    p = plant.PlantParams()
    assert plant.initial_state(p)[4] == pytest.approx(p.P_eq * (0.18 / 0.23) ** 1.4, rel=1e-15)
    assert plant.initial_state(plant.PlantParams(pressure_init="equilibrium"))[4] == p.P_eq
    assert plant.initial_state(plant.PlantParams(pressure_init="absolute", P_init=1e5))[4] == 1e5


@pytest.mark.parametrize(
    "kwargs, fragment",
    [
        ({"m_s0": -1.0}, "PlantParams.m_s0 = -1.0: must be > 0"),
        ({"z_as0": 0.0}, "PlantParams.z_as0 = 0.0: must be > 0"),
        ({"k_s": float("nan")}, "PlantParams.k_s = nan: must be finite"),
        ({"pressure_init": "full"}, "PlantParams.pressure_init = 'full': must be one of"),
        ({"dm_s": 600.0}, "PlantParams.dm_s = 600.0: must be < m_s0"),
    ],
)
def test_invalid_parameters_are_named(kwargs, fragment):
    with pytest.raises(ParameterError, match=fragment.replace("(", r"\(").replace(".", r"\.")):
        plant.PlantParams(**kwargs)


def test_every_problem_reported_together():
    with pytest.raises(ParameterError) as info:
        plant.PlantParams(m_s0=-1.0, m_u=0.0, kappa=5.0)
    assert len(info.value.problems) == 3


def test_bellow_collapse_stops_with_time_and_state():
    # body thrown down onto a nearly flat, unpressurised bellow
    p = plant.PlantParams(z_s_init=-0.175, zdot_s_init=-3.0, pressure_init="absolute", P_init=101325.0)
    x = plant.initial_state(p)
    with pytest.raises(StateError, match=r"bellow collapsed at t = [0-9.e-]+ s: L = -?[0-9.e-]+ m <= 0"):
        for k in range(100):
            x = plant.advance(k * H, x, H, (0.0, 0.0, 0.0), p)


def test_pressure_leaving_range_stops_with_time_and_state():
    p = plant.PlantParams()
    x = plant.initial_state(p)
    with pytest.raises(
        StateError, match=r"bellow pressure out of range at t = [0-9.e-]+ s: P = -?[0-9.e+-]+ Pa"
    ):
        for k in range(2000):
            x = plant.advance(k * H, x, H, (-0.5, 0.0, 0.0), p)  # a sink no valve could be
