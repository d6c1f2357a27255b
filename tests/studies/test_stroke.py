"""The paper road against the bump stop (``studies/stroke.py``): the ranking, the frontier, and the recorded
search, whose best candidates are judged again and whose table is the one docs/tuning.md shows."""

from __future__ import annotations

import json
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from pneucosim.orchestrator.studies import stroke

ROOT = Path(__file__).resolve().parents[2]
RESULT = json.loads((ROOT / stroke.RESULTS).read_text())


def _j(rms, comp, ok=True):
    return {"values": {}, "ok": ok, "paper_rms": rms, "compression": comp, "bump_stop": 0.04}


def test_a_feasible_candidate_ranks_before_every_one_beyond_the_stop_and_a_failed_one_last():
    feasible, beyond, further = _j(5.0, 0.04), _j(0.1, 0.0401), _j(0.1, 0.05)
    assert stroke.rank(feasible) == 5.0  # at the stop is within it: the event counts samples beyond it
    assert (
        stroke.rank(feasible) < stroke.rank(beyond) < stroke.rank(further) < stroke.rank(_j(0, 0, ok=False))
    )


def test_the_frontier_is_the_least_rms_within_each_bound_of_every_candidate_judged():
    judged = [_j(0.5, 0.035), _j(0.3, 0.044), _j(0.2, 0.052), _j(9.0, 0.01, ok=False)]
    s = stroke.summary(judged)
    assert s["frontier"] == {"3.5": 0.5, "4.5": 0.3, "5.0": 0.3, "5.5": 0.2}
    assert s["best_feasible"] is judged[0] and s["best_paper_rms"] is judged[2]
    assert (s["judged"], s["failed"], s["feasible"]) == (4, 1, 1)
    assert s["below_bar"] == {"candidates": 0, "least_compression": None}
    assert stroke.summary(judged[:3] + [_j(0.16, 0.061)])["below_bar"] == {
        "candidates": 1,
        "least_compression": 0.061,
    }
    later = [_j(1.0, 0.05)] * stroke.POPULATION + [_j(0.4, 0.03), _j(0.45, 0.03)]
    assert stroke.summary(later)["last_improved_generation"] == 2
    assert stroke.summary([_j(0.2, 0.05)])["best_feasible"] is None


def test_the_page_shows_the_recorded_search():
    text = (ROOT / "docs" / "tuning.md").read_text()
    assert stroke.render(text, RESULT) == text, (
        "run: python -m pneucosim.orchestrator.studies.stroke docs/tuning.md"
    )
    assert RESULT["population"] == stroke.POPULATION and RESULT["generations"] == stroke.GENERATIONS
    budget = stroke.POPULATION * (stroke.GENERATIONS + 1)
    assert [s["judged"] for s in RESULT["controllers"].values()] == [budget] * len(stroke.CONTROLLERS)
    # the table's stop is the one the runs had: the plant's stroke, as limits.py defaults it
    assert {s["start"]["bump_stop"] for s in RESULT["controllers"].values()} == {stroke.STOP}


@pytest.mark.integration
@pytest.mark.parametrize("controller", list(stroke.CONTROLLERS))
def test_the_recorded_candidates_judge_the_same_again(controller):
    """The paper-road tuning the search starts from, and its best candidate within the stop: the same
    figures, to the bit (the reference gives the same bits on every machine)."""
    s = RESULT["controllers"][controller]
    for recorded in (s["start"], s["best_feasible"]):
        if recorded is None:
            continue
        again = stroke.judge(ROOT, controller, recorded["values"])
        assert {k: again[k] for k in ("ok", "paper_rms", "compression")} == {
            k: recorded[k] for k in ("ok", "paper_rms", "compression")
        }


@pytest.mark.integration
def test_a_small_search_starts_at_the_paper_road_tuning_and_judges_its_budget(monkeypatch):
    monkeypatch.setattr(stroke, "POPULATION", 5)  # differential_evolution needs more than 4
    monkeypatch.setattr(stroke, "GENERATIONS", 1)
    with ThreadPoolExecutor(max_workers=1) as pool:  # in this process: the small budget patched
        judged = stroke.search(ROOT, "LQR", pool)
    assert len(judged) == 5 * 2
    assert judged[0] == RESULT["controllers"]["LQR"]["start"]
    assert len({tuple(j["values"].values()) for j in judged}) == len(judged)
