"""The physical FMUs: validated by fmpy, identical to their pure models, loud on bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu
from numpy.testing import assert_allclose
from pneucosim.fmus.models import plant, road, valve

pytestmark = pytest.mark.integration
H = 1e-3


@pytest.mark.parametrize("model", ["PneumaticQuarterCar", "ProportionalValve", "RoadProfile"])
def test_fmu_validates_with_zero_problems(fmu_dir, model):
    assert validate_fmu(str(fmu_dir / f"{model}.fmu")) == []


def _simulate(path, stop, **kwargs):
    messages = []
    kwargs.setdefault("output_interval", H)
    try:
        result = simulate_fmu(
            str(path),
            stop_time=stop,
            step_size=H,
            debug_logging=True,
            logger=lambda *a: messages.append(a[4].decode()),
            **kwargs,
        )
    except FMICallException as exc:
        return None, messages, exc
    return result, messages, None


def test_plant_fmu_equals_pure_model(fmu_dir):
    names = ["z_s", "zdot_s", "z_u", "zdot_u", "P", "zddot_s", "RTF"]
    result, _, exc = _simulate(fmu_dir / "PneumaticQuarterCar.fmu", 2.0, output=names)
    assert exc is None
    p = plant.PlantParams()
    x = plant.initial_state(p)
    expected = [plant.outputs(0.0, x, (0.0, 0.0, 0.0), p)]
    for k in range(2000):
        x = plant.advance(k * H, x, H, (0.0, 0.0, 0.0), p)
        expected.append(plant.outputs((k + 1) * H, x, (0.0, 0.0, 0.0), p))
    expected = np.array(expected)
    cols = [plant.OUTPUTS.index(n) for n in names]
    for j, name in zip(cols, names):
        # fmpy accumulates time, so sin(omega_m*t) differs in the last bits: 1e-12 of each signal's scale
        scale = np.max(np.abs(expected[:, j]))
        assert_allclose(result[name], expected[:, j], rtol=1e-12, atol=1e-12 * scale, err_msg=name)


def test_road_fmu_equals_pure_model(fmu_dir):
    start = {"kind": "iso8608", "iso_class": "D", "seed": 3}
    result, _, exc = _simulate(fmu_dir / "RoadProfile.fmu", 1.0, start_values=start, output=["z_r", "zdot_r"])
    assert exc is None
    r = road.Road(road.RoadParams(**start))
    expected = np.array([r(t) for t in result["time"]])
    assert_allclose(result["z_r"], expected[:, 0], rtol=1e-12, atol=1e-15)
    assert_allclose(result["zdot_r"], expected[:, 1], rtol=1e-12, atol=1e-15)


def test_valve_fmu_equals_pure_model(fmu_dir):
    t = np.arange(0, 1.0 + H / 2, H)
    signal = np.zeros(len(t), dtype=[("time", float), ("u", float), ("P", float)])
    signal["time"] = t
    signal["u"] = 12.0 * np.sin(2 * math.pi * 3 * t)
    signal["P"] = 1.2e6 + 2e5 * np.cos(2 * math.pi * t)
    result, _, exc = _simulate(
        fmu_dir / "ProportionalValve.fmu", 1.0, input=signal, output=["mdot", "u_applied"]
    )
    assert exc is None
    p = valve.ValveParams()
    # fmpy sets the inputs at t, steps, and records at t + h: a recorded output belongs to the previous inputs
    u = np.interp(result["time"], t, signal["u"])
    P = np.interp(result["time"], t, signal["P"])
    expected = np.array([valve.outputs(0.0, ui, Pi, p) for ui, Pi in zip(u, P)])
    assert_allclose(result["mdot"][1:], expected[:-1, 0], rtol=1e-12, atol=1e-15)
    assert_allclose(result["u_applied"][1:], expected[:-1, 1], rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize(
    "model, start, fragment",
    [
        ("PneumaticQuarterCar", {"m_s0": -1.0}, "PlantParams.m_s0 = -1.0: must be > 0"),
        ("PneumaticQuarterCar", {"z_as0": 0.0}, "PlantParams.z_as0 = 0.0: must be > 0"),
        ("PneumaticQuarterCar", {"k_st": float("nan")}, "PlantParams.k_st = nan: must be finite"),
        ("ProportionalValve", {"u_L": 0.0}, "ValveParams.u_L = 0.0: must be > 0"),
        ("RoadProfile", {"kind": "gravel"}, "RoadParams.kind = 'gravel': must be one of"),
    ],
)
def test_invalid_parameter_fails_initialization_with_message(fmu_dir, model, start, fragment):
    result, messages, exc = _simulate(fmu_dir / f"{model}.fmu", 0.1, start_values=start)
    assert exc is not None and "fmi2ExitInitializationMode" in str(exc)
    assert any(fragment in m for m in messages), messages


def test_nan_input_fails_the_step_naming_the_input(fmu_dir):
    t = np.array([0.0, 1.0])
    signal = np.array(
        [(0.0, float("nan"), 1e6), (1.0, float("nan"), 1e6)],
        dtype=[("time", float), ("u", float), ("P", float)],
    )
    assert len(t) == len(signal)
    result, messages, exc = _simulate(fmu_dir / "ProportionalValve.fmu", 0.1, input=signal)
    # the FMU ends the step with fmi2Discard; fmpy.simulate_fmu then returns the truncated result
    assert exc is None and result["time"][-1] < 0.1
    assert any("input u = nan is not finite at t = 0 s" in m for m in messages), messages


def test_collapse_stops_the_step_with_time_and_state(fmu_dir):
    start = {"z_s_init": -0.175, "zdot_s_init": -3.0, "pressure_init": "absolute", "P_init": 101325.0}
    result, messages, exc = _simulate(
        fmu_dir / "PneumaticQuarterCar.fmu", 0.2, start_values=start, output=["z_s", "P"]
    )
    assert exc is None and result["time"][-1] < 0.2 and np.all(np.isfinite(result["P"]))
    assert any("bellow collapsed at t = " in m and "z_s = " in m for m in messages), messages
