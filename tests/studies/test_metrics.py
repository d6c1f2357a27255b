"""Metrics on signals with known answers, and the W_k weighting against ISO 2631-1's tabulated factors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pneucosim.orchestrator.studies import metrics, wk_weighting

# ISO 2631-1:1997 Table 3, W_k weighting factors x 1000 at one-third-octave centre frequencies
WK_TABLE = {
    0.5: 418,
    0.63: 459,
    0.8: 477,
    1.0: 482,
    1.25: 484,
    1.6: 494,
    2.0: 531,
    2.5: 631,
    3.15: 804,
    4.0: 967,
    5.0: 1039,
    6.3: 1054,
    8.0: 1036,
    10.0: 988,
    12.5: 902,
    16.0: 768,
    20.0: 636,
    25.0: 513,
    31.5: 405,
    40.0: 314,
    50.0: 246,
    63.0: 186,
    80.0: 132,
}


def test_rms_of_a_sine():
    t = np.arange(0, 10, 1e-3)
    assert metrics.rms(0.3 * np.sin(2 * math.pi * 2 * t)) == pytest.approx(0.3 / math.sqrt(2), rel=1e-6)


@pytest.mark.parametrize("f, factor", sorted(WK_TABLE.items()))
def test_wk_gain_matches_iso_table(f, factor):
    # the table rounds to three digits and uses nominal (not exact) band centres: 1 % covers both
    assert wk_weighting.wk_gain(f)[0] * 1000 == pytest.approx(factor, rel=0.01)


def test_wk_filter_weights_a_sine_by_its_gain():
    fs, f = 1000.0, 4.0
    t = np.arange(0, 20, 1 / fs)
    y = wk_weighting.wk_filter(np.sin(2 * math.pi * f * t), fs)
    steady = y[t > 5]
    assert metrics.rms(steady) / (1 / math.sqrt(2)) == pytest.approx(wk_weighting.wk_gain(f)[0], rel=0.01)


def test_settling_time_of_a_known_decay():
    t = np.arange(0, 10, 1e-3)
    x = 0.05 * np.exp(-t)
    assert metrics.settling_time(t, x, 1e-3) == pytest.approx(math.log(50), abs=1e-3)
    assert metrics.settling_time(t, 0.01 * np.sin(t), 1e-3) is None


def test_compute_on_a_synthetic_run():
    t = np.arange(0, 10.001, 1e-3)
    sig = {
        "time": t,
        "plant.zddot_s": np.sin(2 * math.pi * t),
        "plant.RSD": 0.5 * np.cos(t),
        "plant.RTF": -0.2 * np.ones_like(t),
        "controller.u": 3.0 * np.ones_like(t),
        "valve.u_applied": np.clip(3.0 * np.ones_like(t), -10, 10),
        "plant.z_s": 0.05 * np.exp(-t),
    }
    m = metrics.compute(sig)
    assert m["rms_acceleration"] == pytest.approx(1 / math.sqrt(2), rel=1e-3)
    assert m["max_abs_rsd"] == pytest.approx(0.5) and m["max_rtf"] == pytest.approx(0.2)
    assert m["rms_command"] == pytest.approx(3.0) and m["max_abs_command"] == pytest.approx(3.0)
    assert m["settling_time"] == pytest.approx(math.log(50), abs=1e-3)


def test_compare_flags_a_variant_whose_cosimulation_is_off_its_reference():
    from pneucosim.orchestrator.studies import compare

    result = {
        "variants": {"passive": {"rms_acceleration": 1.0}, "back_ppf": {"rms_acceleration": 0.957}},
        "reference": {"passive": {"rms_acceleration": 0.99}, "back_ppf": {"rms_acceleration": 0.531}},
    }
    d = compare.agreement(result)
    assert d["passive"] == pytest.approx(100 * (1.0 / 0.99 - 1)) and d["back_ppf"] == pytest.approx(
        80.2, abs=0.1
    )
    assert compare.flagged(result) == ["back_ppf"]
    table = compare.agreement_table(result)
    assert "| Back-PPF | 0.957 | 0.531 | **+80.2 %, over 3 %** |" in table
    assert "| Passive | 1.000 | 0.990 | +1.0 % |" in table
