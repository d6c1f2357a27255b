"""Coupling by signal kind: an input fed by a sample (a discrete output, the controller's command) is held
over a step; one fed by a continuous physical output gets the scenario's extrapolation; ``extrapolate``
names an input's own choice."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pneucosim
import pytest
from fmpy import read_model_description

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "scenarios" / "paper-sine.toml"

pytestmark = pytest.mark.integration


def _variability(fmu: Path) -> dict:
    md = read_model_description(str(fmu))
    return {v.name: v.variability for v in md.modelVariables if v.causality == "output"}


def test_the_controller_declares_its_outputs_as_samples_and_the_plant_as_continuous(fmu_dir):
    controller = _variability(fmu_dir / "AdaptiveFuzzyController.fmu")
    assert controller["u"] == "discrete" and set(controller.values()) == {"discrete"}
    for name in ("PneumaticQuarterCar", "ProportionalValve", "RoadProfile"):
        assert set(_variability(fmu_dir / f"{name}.fmu").values()) == {"continuous"}, name


def _short(**changes):
    return pneucosim.run(PAPER, stop_time=0.05, report=False, **changes)


def test_the_command_is_held_and_the_measurements_extrapolated_by_default():
    r = _short(step=1e-3)
    inputs = r.metadata["master"]["inputs"]
    assert inputs["valve.u"] == "zoh"
    assert inputs["plant.mdot"] == inputs["controller.z_s"] == inputs["valve.P"] == "linear"
    assert set(_short(step=1e-3, extrapolation="zoh").metadata["master"]["inputs"].values()) == {"zoh"}


def test_the_rule_is_what_runs_and_extrapolate_overrides_it():
    by_kind = _short(step=1e-3)
    named = _short(step=1e-3, extrapolate={"valve.u": "zoh"})
    ramp = _short(step=1e-3, extrapolate={"valve.u": "linear"})
    assert ramp.metadata["master"]["inputs"]["valve.u"] == "linear"
    a, b, c = (x.signals["plant.zddot_s"] for x in (by_kind, named, ramp))
    assert np.array_equal(a, b)  # held by its kind is the same run as held by name, bit for bit
    assert not np.array_equal(a, c)  # and extrapolating the command is another
