"""The start with the valve held (orchestrator/studies/adaptation.py): the plant alone, from the paper
scenario's initial state; what docs/model.md and docs/tuning.md quote of it."""

from __future__ import annotations

import math
from pathlib import Path

from pneucosim.orchestrator.studies import adaptation

ROOT = Path(__file__).resolve().parents[2]


def test_the_start_with_the_valve_held():
    r = adaptation.start("paper-sine", ROOT)
    full, at_uL, shut = r["full flow"], r["at u_L"], r["valve shut"]
    assert full["voltage"] == 10.0 and 7.6 < at_uL["voltage"] < 7.7 and shut["voltage"] == 0.0
    assert math.isclose(full["flow"], 0.2) and math.isclose(at_uL["flow"], 0.02 * at_uL["voltage"])
    assert full["a0"] == at_uL["a0"] == shut["a0"] < -4.7
    # more flow stops the fall sooner and costs less; shut, the body stops on the spring after ~0.18 s
    assert full["t0"] < at_uL["t0"] < shut["t0"]
    assert full["cost"] < at_uL["cost"] < shut["cost"]
    assert 0.016 < full["t0"] < 0.017 and 0.019 < at_uL["t0"] < 0.021
    assert math.isclose(at_uL["cost"], math.sqrt(at_uL["integral"] / 10.0))
    # the fall is shorter than the 1-s window the event is searched in, and the cost of a falling body
    # is at most a(0)^2 t0 (|a| only shrinks towards zero)
    for row in r.values():
        assert row["integral"] <= row["a0"] ** 2 * row["t0"]
