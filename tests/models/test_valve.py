"""Valve: dead zone (6) and saturation (2) point by point, flow direction factor, spool lag."""

from __future__ import annotations

import math

import pytest
from numpy.testing import assert_allclose
from pneucosim.fmus.models import valve
from pneucosim.fmus.numerics.validation import ParameterError

P = valve.ValveParams()


@pytest.mark.parametrize(
    "u, expected",
    [
        (0.0, 0.0),
        (0.5, 0.0),
        (0.49, 0.0),
        (0.6, 1.0 * (0.6 - 0.5)),
        (5.0, 4.5),
        (-0.4, 0.9 * 0.0),
        (-0.39, 0.0),
        (-1.4, 0.9 * (-1.4 + 0.4)),
        (-20.0, 0.9 * (-19.6)),
    ],
)
def test_dead_zone_eq6(u, expected):
    assert valve.dead_zone(u, P) == pytest.approx(expected, abs=1e-15)


@pytest.mark.parametrize("v", [-50.0, -10.0, -3.0, -0.1, 0.0, 1e-6, 0.5, 4.0, 10.0, 1e3])
def test_saturation_eq2(v):
    u_L = 10.0
    assert valve.saturation(v, u_L) == pytest.approx(
        u_L * math.erf(math.sqrt(math.pi) * v / (2 * u_L)), rel=1e-15
    )
    assert abs(valve.saturation(v, u_L)) <= u_L


def test_saturation_slope_one_at_zero_and_limit():
    assert valve.saturation(1e-7, 10.0) / 1e-7 == pytest.approx(1.0, rel=1e-9)
    assert valve.saturation(1e4, 10.0) == pytest.approx(10.0, rel=1e-12)


def test_flow_direction_and_fading():
    # fills from the supply, exhausts to ambient, never the wrong way
    assert valve.mass_flow(5.0, 5e5, P) == pytest.approx(0.02 * 5.0)
    assert valve.mass_flow(-5.0, 5e5, P) == pytest.approx(-0.02 * 5.0)
    assert valve.mass_flow(5.0, P.P_s, P) == 0.0
    assert valve.mass_flow(-5.0, P.P_atm, P) == 0.0
    assert valve.mass_flow(5.0, P.P_s - 0.5e5, P) == pytest.approx(0.5 * 0.1)
    assert valve.mass_flow(-5.0, P.P_atm + 0.25e5, P) == pytest.approx(-0.25 * 0.1)


def test_spool_lag_is_exact_first_order():
    p = valve.ValveParams(tau=0.01)
    v = 0.0
    for _ in range(10):
        v = valve.advance_spool(v, 3.0, 1e-3, p)
    target = valve.applied_voltage(3.0, p)
    assert_allclose(v, target * (1 - math.exp(-0.01 / 0.01)), rtol=1e-12)


def test_invalid_valve_parameters():
    with pytest.raises(ParameterError, match=r"ValveParams\.u_L = -1\.0: must be > 0"):
        valve.ValveParams(u_L=-1.0)
    with pytest.raises(ParameterError, match=r"ValveParams\.u_L = nan: must be finite"):
        valve.ValveParams(u_L=float("nan"))
