"""Road profiles: the paper's sine, the cosine bump, and ISO 8608 PSD of the random road."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pneucosim.fmus.models import road
from pneucosim.fmus.numerics.validation import ParameterError
from scipy.signal import welch


def test_sine_is_the_papers():
    r = road.Road(road.RoadParams())
    for t in (0.0, 0.1, 0.37, 2.0):
        z, zd = r(t)
        assert z == pytest.approx(0.02 * math.sin(2 * math.pi * t), abs=1e-15)
        assert zd == pytest.approx(0.04 * math.pi * math.cos(2 * math.pi * t), abs=1e-14)


def test_bump_shape_and_derivative():
    p = road.RoadParams(kind="bump", bump_height=0.05, bump_length=2.0, speed=20 / 3.6, bump_start=0.5)
    r = road.Road(p)
    t_mid = 0.5 + 1.0 / p.speed
    assert r(t_mid)[0] == pytest.approx(0.05)
    assert r(0.4) == (0.0, 0.0) and r(0.5 + 2.0 / p.speed + 0.01) == (0.0, 0.0)
    t, dt = 0.6, 1e-6
    assert r(t)[1] == pytest.approx((r(t + dt)[0] - r(t - dt)[0]) / (2 * dt), rel=1e-6)


@pytest.mark.parametrize("iso_class", ["B", "D"])
def test_iso8608_psd_matches_class(iso_class):
    speed = 60 / 3.6
    p = road.RoadParams(kind="iso8608", iso_class=iso_class, speed=speed, seed=7)
    r = road.Road(p)
    fs = 200.0  # [Hz]; spatial sampling dx = speed/fs
    t = np.arange(0, 600.0, 1 / fs)
    # the profile's own harmonics summed as arrays (120 000 samples; the road sums term by term, far slower),
    # and the road itself at a few samples of them
    z = np.cos(np.outer(t, r._omega) + r._phase) @ r._amp - r._offset
    for i in (0, 1, 4567, len(t) - 1):
        assert r(t[i])[0] == pytest.approx(z[i], abs=1e-12)
    dx = speed / fs
    n, G = welch(z, fs=1 / dx, nperseg=8192)
    band = (n > 0.05) & (n < 2.0)
    slope, intercept = np.polyfit(np.log(n[band] / road.ISO8608_N0), np.log(G[band]), 1)
    # the class is defined by G_d(n0) within a factor 2 of its geometric mean, waviness w = 2
    assert slope == pytest.approx(-2.0, abs=0.1)
    assert math.exp(intercept) == pytest.approx(road.ISO8608_GD0[iso_class], rel=0.2)
    assert r(0.0)[0] == 0.0


def test_iso8608_reproducible_and_seed_dependent():
    a = road.Road(road.RoadParams(kind="iso8608", seed=1))
    b = road.Road(road.RoadParams(kind="iso8608", seed=1))
    c = road.Road(road.RoadParams(kind="iso8608", seed=2))
    assert a(3.3) == b(3.3)
    assert a(3.3) != c(3.3)


def test_unknown_kind_named():
    with pytest.raises(ParameterError, match=r"RoadParams\.kind = 'gravel': must be one of 'sine', 'bump'"):
        road.RoadParams(kind="gravel")
