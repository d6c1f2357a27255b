"""Controller blocks against analytic cases, and the closed loop in-process on the paper scenario."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from pneucosim import controller as ctl
from pneucosim.controller import baselines, command_filter, endstop, fuzzy, observer, ppf
from pneucosim.fmus.numerics.integrators import rk4
from pneucosim.fmus.numerics.validation import ParameterError

from tests import plain_loop

G = ctl.ControllerGains()


@pytest.mark.parametrize("phi", [-0.97, -0.5, -1e-3, 0.0, 0.2, 0.9, 0.979])
def test_ppf_transform_round_trip(phi):
    z = ppf.transform(phi, 0.98, 0.98)
    assert ppf.Q(z, 0.98, 0.98) == pytest.approx(phi, abs=1e-13)
    assert ppf.transform(ppf.Q(0.7, 0.9, 0.6), 0.9, 0.6) == pytest.approx(0.7, abs=1e-12)


def test_ppf_derivative_and_bound():
    lam, lamdot, _, _ = ppf.bound(0.0, 0.058, 0.0058, 2.2)
    assert lam == 0.058 and lamdot == pytest.approx(-2.2 * (0.058 - 0.0058))
    assert ppf.bound(50.0, 0.058, 0.0058, 2.2)[0] == pytest.approx(0.0058)
    phi, d = 0.3, 1e-6
    num = (ppf.transform(phi + d, 0.98, 0.98) - ppf.transform(phi - d, 0.98, 0.98)) / (2 * d)
    assert ppf.dz_dphi(phi, 0.98, 0.98)[0] == pytest.approx(num, rel=1e-8)
    assert ppf.clamp_phi(1.2, 0.98, 0.98, 1e-6) == (0.98 - 1e-6, True)
    assert ppf.clamp_phi(0.1, 0.98, 0.98, 1e-6) == (0.1, False)


@pytest.mark.parametrize("w", [30.0, 300.0, 900.0])
def test_command_filter_gain_and_phase(w):
    rho, o = 300.0, 0.5
    f = lambda t, x, u, p: list(command_filter.rhs(x[0], x[1], math.sin(w * t), rho, o))
    h = 1e-5
    x = [0.0, 0.0]
    n_per = round(2 * math.pi / w / h)
    xs, ts = [], []
    for k in range(40 * n_per):
        x = rk4(f, k * h, x, h, 1, None, None)
        if k >= 30 * n_per:
            xs.append(x[0])
            ts.append((k + 1) * h)
    ts, xs = np.array(ts), np.array(xs)
    A = np.column_stack([np.sin(w * ts), np.cos(w * ts)])
    (a, b), *_ = np.linalg.lstsq(A, xs, rcond=None)
    H = command_filter.frequency_response(w, rho, o)
    assert math.hypot(a, b) == pytest.approx(abs(H), rel=1e-4)
    assert math.atan2(b, a) == pytest.approx(np.angle(H), abs=1e-4)


def test_fuzzy_basis_sums_to_one_everywhere():
    rng = np.random.default_rng(0)
    for x1, x2, x5 in rng.normal(scale=[0.1, 2.0, 500.0], size=(200, 3)):
        n1, n2, n5 = (fuzzy.normalized(v, s) for v, s in ((x1, 0.05), (x2, 0.5), (x5, 5.0)))
        S = fuzzy.basis(n1, n2, n5)
        assert len(S) == 27 and min(S) >= 0.0
        assert sum(S) == pytest.approx(1.0, abs=1e-14)
    m = fuzzy.memberships(0.05, 0.05)
    assert m == pytest.approx((math.exp(-4.0), math.exp(-1.0), 1.0))
    assert fuzzy.normalized(0.02, 0.05) == pytest.approx(
        tuple(v / sum(fuzzy.memberships(0.02, 0.05)) for v in fuzzy.memberships(0.02, 0.05))
    )


def test_observer_converges_on_known_plant():
    """Triple integrator x1''' = g*u with exact g and zero fuzzy terms: the error obeys xtilde' = A xtilde."""
    gain = 23.8
    a = (G.a1, G.a2, G.a3)

    def f(t, s, u, p):
        x, xh = s[:3], s[3:]
        uu = math.sin(3 * t)
        dx = [x[1], x[2], gain * uu]
        dxh = observer.observer_rhs(xh, x[0] - xh[0], 0.0, 0.0, gain * uu, a)
        return [*dx, *dxh]

    s = rk4(f, 0.0, [0.05, 0.1, -1.0, 0.05, 0.0, 0.0], 15.0, 15000, None, None)
    assert_allclose(s[3:], s[:3], atol=1e-6)


def test_adaptive_weights_bounded_by_sigma_modification():
    """theta' = omega*(c(t)*S - xi*theta) with |c| <= C and sum(S) = 1 keeps |theta_i| <= C/xi."""
    omega, xi, C = 0.5, 0.3, 40.0

    def f(t, th, u, p):
        S = fuzzy.basis(fuzzy.normalized(math.sin(t), 0.5), fuzzy.normalized(math.cos(2 * t), 0.5))
        c = C * math.sin(7 * t) ** 2
        return [omega * (c * s - xi * v) for s, v in zip(S, th)]

    th = [0.0] * 9
    peak = 0.0
    for k in range(2000):
        th = rk4(f, k * 0.05, th, 0.05, 2, None, None)
        peak = max(peak, max(abs(v) for v in th))
    assert peak <= C / xi


def test_back_ppf_analytic_derivatives_match_numerical():
    """The hand-derived alphadot_1 and alphaddot_1 of Back-PPF against central differences along a path."""
    g = G
    x1 = lambda t: 0.03 * math.cos(2 * t) + 0.01
    x2 = lambda t: -0.06 * math.sin(2 * t)
    a2 = lambda t: -0.12 * math.cos(2 * t)
    y = lambda t: (x1(t), x2(t), 0.0, 0.0, 9.81)
    alpha = lambda t: baselines._step1_ppf(y(t), t, a2(t), g)[0]
    t, d = 0.7, 1e-5
    _, ad, add, c1, c1d, _, _ = baselines._step1_ppf(y(t), t, a2(t), g)
    assert ad == pytest.approx((alpha(t + d) - alpha(t - d)) / (2 * d), rel=1e-6)
    assert add == pytest.approx((alpha(t + d) - 2 * alpha(t) + alpha(t - d)) / d**2, rel=1e-4)
    c = lambda t: baselines._step1_ppf(y(t), t, a2(t), g)[3]
    assert c1d == pytest.approx((c(t + d) - c(t - d)) / (2 * d), rel=1e-6)


@pytest.mark.parametrize(
    "kwargs, fragment",
    [
        ({"rho_m": 0.0}, "ControllerGains.rho_m = 0.0: must be > 0"),
        ({"tau_min": -0.1}, "ControllerGains.tau_min = -0.1: must be > 0"),
        ({"lambda_inf": 0.1}, "ControllerGains.lambda_inf = 0.1: must be < lambda_0"),
        ({"variant": "h_infinity"}, "ControllerGains.variant = 'h_infinity': must be one of"),
        ({"k1": float("nan")}, "ControllerGains.k1 = nan: must be finite"),
        ({"endstop_bump": -0.03}, "ControllerGains.endstop_bump = -0.03: must be >= 0"),
    ],
)
def test_invalid_gains_are_named(kwargs, fragment):
    with pytest.raises(ParameterError) as info:
        ctl.ControllerGains(**kwargs)
    assert fragment in str(info.value)


@pytest.mark.parametrize("variant", ctl.VARIANTS)
def test_closed_loop_every_variant_runs_10s_finite(variant):
    rec, state = plain_loop.run(variant, 10.0)
    for name, values in rec.items():
        assert np.all(np.isfinite(values)), name
    if variant in ("proposed", "back_ppf"):
        outside = (rec["e1"] <= rec["lower"]) | (rec["e1"] >= rec["upper"])
        # a violation seen at a communication point is always counted by the controller
        assert not outside.any() or state.ppf_violations > 0
    if variant == "passive":
        assert np.all(rec["u"] == 0.0)


def test_the_variant_registry_is_in_the_order_of_the_kernels_codes():
    from pneucosim.controller import variants

    assert tuple(variants.REGISTRY) == ctl.VARIANTS  # the index is the variant's code in kernels.c
    assert all(v.name == name for name, v in variants.REGISTRY.items())


def _at(travel: float, rate: float = 0.0):
    """A measurement with the suspension at ``travel`` from ride height (``z_s - z_u``) moving at ``rate``."""
    return (0.01 + travel, 0.2 + rate, 0.01, 0.2, 9.81)


def test_the_end_stop_supervisor_is_off_by_default_and_leaves_every_command_alone():
    g = ctl.ControllerGains()
    for travel in (-0.2, -0.035, 0.0, 0.035, 0.2):
        for u in (-10.0, -3.0, -0.0, 0.0, 2.5, 10.0):
            assert endstop.supervise(u, _at(travel, -5 * travel), g) is u


def test_the_end_stop_fills_beyond_the_bump_threshold_and_vents_beyond_the_rebound_one():
    g = ctl.ControllerGains(
        endstop_bump=0.03, endstop_rebound=0.04, endstop_horizon=0.05, endstop_gain=1000.0
    )
    assert endstop.supervise(-3.0, _at(-0.029), g) == -3.0  # within both thresholds: the law's own
    assert endstop.supervise(2.0, _at(0.039), g) == 2.0
    # compression 2 cm closing at 0.3 m/s: predicted 3.5 cm, 5 mm beyond: venting stops, 5 V of fill
    assert endstop.supervise(-3.0, _at(-0.02, -0.3), g) == pytest.approx(5.0)
    assert endstop.supervise(1.0, _at(-0.02, -0.3), g) == pytest.approx(6.0)
    assert endstop.supervise(-3.0, _at(-0.02, +0.3), g) == -3.0  # opening again: no prediction
    assert endstop.supervise(-3.0, _at(-0.05), g) == g.valve_u_L  # clipped at the valve's u_L
    # extension 4.2 cm: filling stops and 2 V vent; a venting law vents more
    assert endstop.supervise(4.0, _at(0.042), g) == pytest.approx(-2.0)
    assert endstop.supervise(-4.0, _at(0.042), g) == pytest.approx(-6.0)
    assert endstop.supervise(4.0, _at(0.1), g) == -g.valve_u_L
    one_side = ctl.ControllerGains(endstop_bump=0.03)
    assert endstop.supervise(4.0, _at(0.1), one_side) == 4.0  # the rebound side off
