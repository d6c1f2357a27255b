"""The end-stop supervisor (``controller/endstop.py``) on the shipped tuning: the paper road never wakes it,
so its runs are those without it to the bit; on the road set's bumps it keeps the suspension within the
bump stop that the tuning alone crosses (docs/tuning.md, "An end-stop supervisor")."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pneucosim.orchestrator.studies import cosim, reference, road_table
from pneucosim.orchestrator.studies.metrics import compute

ROOT = Path(__file__).resolve().parents[2]
TUNED = ROOT / "scenarios" / "paper-sine-tuned.toml"


def _with_end_stop(sc):
    return sc.with_merged(parameters={"controller": road_table.ENDSTOP})


@pytest.mark.integration
@pytest.mark.parametrize("step", [None, 2.5e-4], ids=["shipped step", "0.25 ms"])
def test_the_paper_road_never_wakes_the_end_stop_of_the_shipped_tuning(step):
    sc = cosim.load(TUNED)
    sc = sc if step is None else sc.with_merged(step=step)
    plain = {}
    for simulate in (cosim.simulate, reference.simulate) if step is None else (cosim.simulate,):
        plain[simulate] = simulate(sc)
        guarded = simulate(_with_end_stop(sc))
        assert plain[simulate].complete and guarded.complete
        assert plain[simulate].signals.keys() == guarded.signals.keys()
        moved = [k for k, v in plain[simulate].signals.items() if not np.array_equal(v, guarded.signals[k])]
        assert not moved, (simulate.__module__, moved)
    # and the parameter reaches the controller FMU: 1 cm inside the paper road's compression, it acts
    woken = cosim.simulate(sc.with_merged(parameters={"controller": {"endstop_bump": 0.016}}))
    assert not np.array_equal(woken.signals["controller.u"], plain[cosim.simulate].signals["controller.u"])


@pytest.mark.integration
def test_the_end_stop_keeps_the_20_kmh_bump_within_the_stop_the_shipped_tuning_crosses():
    case = next(c for _, c in road_table.cases(ROOT) if c.name == "bump 20 km/h")
    base = cosim.load(TUNED)
    sc = case.scenario(base).with_merged(stop_time=4.0)
    without, with_ = (reference.simulate(s) for s in (sc, _with_end_stop(sc)))
    stop = without.metadata["limits"]["bump_stop"]
    m0, m1 = (compute(r.signals, limits=r.metadata["limits"]) for r in (without, with_))
    assert m0["max_compression"] > stop >= m1["max_compression"], (
        m0["max_compression"],
        m1["max_compression"],
    )
    assert m1["bump_stop_samples"] == 0 < m0["bump_stop_samples"]
