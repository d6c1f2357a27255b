"""Physical limits as typed events (orchestrator/studies/limits.py): wheel lift-off, travel beyond the bump
and rebound stops, bellow pressure out of range; counted over recorded samples, shown in metrics, metadata,
the report and ``compare``; warnings by default, faults under ``[limits] strict = true`` or ``run --strict``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from pneucosim import workflows
from pneucosim.orchestrator.cli import main
from pneucosim.orchestrator.engine import domain, scenario
from pneucosim.orchestrator.engine.errors import ScenarioError
from pneucosim.orchestrator.studies import compare, cosim, limits, metrics, reference

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"
BUMP = SCENARIOS / "bump-20kmh.toml"


def _limit_events(meta: dict) -> dict:
    return {e["event"]: e for e in meta["events"] if e["event"] in limits.EVENTS}


def test_the_defaults_follow_the_plant_and_the_valve():
    sc = scenario.load(BUMP)
    loop = reference.build(sc)
    lim = limits.of({}, loop.pp, loop.vp, "plant")
    assert (lim.bump_stop, lim.rebound_stop) == (loop.pp.z_M, loop.pp.z_M) == (0.04, 0.04)
    assert (lim.P_min, lim.P_max) == (loop.pp.P_atm, loop.vp.P_s) == (101325.0, 20e5)
    assert not lim.strict
    moved = workflows.load(sc, parameters={"plant": {"z_M": 0.06}, "valve": {"P_s": 15e5}})
    loop = reference.build(moved)
    lim = limits.of({"rebound_stop": 0.1}, loop.pp, loop.vp, "plant")
    assert (lim.bump_stop, lim.rebound_stop, lim.P_max) == (0.06, 0.1, 15e5)


@pytest.mark.parametrize(
    "table, said",
    [
        ({"bogus": 1.0}, "limits.bogus: unknown key"),
        ({"bump_stop": -0.01}, "limits.bump_stop = -0.01: must be a number > 0"),
        ({"P_max": "high"}, "limits.P_max = 'high': must be a number > 0"),
        ({"P_min": 3e5, "P_max": 2e5}, "limits.P_min = 300000.0: must be below limits.P_max"),
        ({"strict": "yes"}, "limits.strict = 'yes': must be true or false"),
    ],
)
def test_a_bad_limits_table_is_refused_before_anything_runs(tmp_path, table, said):
    path = tmp_path / "s.toml"
    body = "".join(f"{k} = {json.dumps(v)}\n" for k, v in table.items())
    path.write_text(BUMP.read_text().replace('system = "paper-loop.ssd"', f'system = "{SCENARIOS}/paper-loop.ssd"')
                    + f"\n[limits]\n{body}")  # fmt: skip
    with pytest.raises(ScenarioError) as info:
        cosim.check_scenario(path)
    assert any(said in p for p in info.value.problems), info.value.problems


def test_the_generic_engine_knows_no_limits_but_strict():
    assert domain.GENERIC.limits({"strict": True}, {}, {}) == ({}, [])
    _, problems = domain.GENERIC.limits({"bump_stop": 0.04}, {}, {})
    assert problems and "limits.bump_stop: unknown key" in problems[0]


def test_the_counts_are_the_same_block_by_block():
    t = np.arange(0.0, 1.0, 1e-3)
    sig = {
        "time": t,
        "plant.z_s": 0.06 * np.sin(2 * np.pi * 3 * t),
        "plant.z_u": np.zeros_like(t),
        "plant.RTF": 1.2 * np.cos(2 * np.pi * 5 * t),
        "plant.P": 12e5 + 10e5 * np.sin(2 * np.pi * 2 * t),
    }
    lim = {"instance": "plant", "z_M": 0.04, "bump_stop": 0.05, "rebound_stop": 0.04, "P_min": 2.5e5,
           "P_max": 20e5, "strict": False}  # fmt: skip
    whole = limits.Counter(lim)
    whole.feed(sig)
    parts = limits.Counter(lim)
    for start in range(0, len(t), 97):
        parts.feed({k: v[start : start + 97] for k, v in sig.items()})
    assert whole.events() == parts.events() and whole.metrics() == parts.metrics()
    got = {e["event"]: e for e in whole.events()}
    assert set(got) == set(limits.EVENTS)
    assert got["wheel_lift_off"]["count"] == int(np.count_nonzero(sig["plant.RTF"] >= 1.0))
    assert got["rebound_stop_exceeded"]["count"] == int(np.count_nonzero(sig["plant.z_s"] > 0.04))
    assert got["bump_stop_exceeded"]["count"] == int(np.count_nonzero(sig["plant.z_s"] < -0.05))
    assert got["bellow_pressure_low"]["peak"] == pytest.approx(2e5, rel=1e-3)
    m = metrics.compute(sig, limits=lim)
    assert m["lift_off_samples"] == got["wheel_lift_off"]["count"]
    assert m["max_extension"] == pytest.approx(0.06, rel=1e-3)
    assert "lift_off_samples" not in metrics.compute(sig)  # without the run's limits: not counted


@pytest.mark.integration
def test_the_tuned_controller_lifts_the_wheel_on_a_5_hz_sine():
    """Issue 25: on a 5 Hz sine the tuned controller drives the relative tire force to 1.30; lift-off is
    flagged (RTF >= 1), the passive car on the same road keeps its wheel on it."""
    road = {"road": {"frequency": 5.0}}
    r = workflows.run(SCENARIOS / "paper-sine-tuned.toml", stop_time=2.0, parameters=road)
    assert r.complete  # a warning, not a fault
    lift = _limit_events(r.metadata)["wheel_lift_off"]
    assert lift["severity"] == "warning" and lift["instance"] == "plant"
    assert 1.2 < lift["first_time"] < 1.4 and lift["peak"] > 1.1 and lift["limit"] == 1.0
    rtf = r.signals["plant.RTF"]
    assert lift["count"] == r.metrics["lift_off_samples"] == int(np.count_nonzero(rtf >= 1.0)) > 0
    assert lift["first_time"] == float(r.signals["time"][np.argmax(rtf >= 1.0)])
    assert lift in r.metrics["events"]  # metrics.json carries the events too
    passive = workflows.run(SCENARIOS / "paper-sine-passive.toml", stop_time=2.0, parameters=road)
    assert "wheel_lift_off" not in _limit_events(passive.metadata)
    assert passive.metrics["lift_off_samples"] == 0


@pytest.mark.integration
def test_travel_beyond_the_stops_in_co_simulation_and_in_the_reference():
    sc = scenario.load(BUMP).with_changes(stop_time=1.0)
    for run in (cosim.simulate(sc), reference.simulate(sc)):
        bump = _limit_events(run.metadata)["bump_stop_exceeded"]
        travel = run.signals["plant.z_s"] - run.signals["plant.z_u"]
        assert bump["count"] == int(np.count_nonzero(travel < -0.04)) > 50
        assert 0.6 < bump["first_time"] < 0.7 and bump["peak"] == pytest.approx(-travel.min())
        assert bump["peak"] > 0.05 and bump["unit"] == "m"
        assert run.metadata["limits"]["bump_stop"] == 0.04
    # a softer limit where the stop is further: no event
    assert "bump_stop_exceeded" not in _limit_events(
        cosim.simulate(workflows.load(sc, limits={"bump_stop": 0.06})).metadata
    )
    # the paper's initial state is beyond the rebound stop: z_s(0) = 5 cm, z_M = 4 cm
    paper = cosim.simulate(scenario.load(SCENARIOS / "paper-sine.toml").with_changes(stop_time=0.1))
    rebound = _limit_events(paper.metadata)["rebound_stop_exceeded"]
    assert (
        rebound["first_time"] == 0.0
        and rebound["peak"] == pytest.approx(0.05)
        and 0.01 < rebound["last_time"] < 0.05
    )


@pytest.mark.integration
def test_bellow_pressure_out_of_range():
    literal = cosim.simulate(
        scenario.load(SCENARIOS / "paper-sine-literal-x5.toml").with_changes(stop_time=0.2)
    )
    low = _limit_events(literal.metadata)["bellow_pressure_low"]  # the paper's literal 1e5 Pa < P_atm
    assert low["first_time"] == 0.0 and low["peak"] == 1e5 and low["limit"] == 101325.0
    assert low["count"] == int(np.count_nonzero(literal.signals["plant.P"] < 101325.0))
    sc = workflows.load(SCENARIOS / "paper-sine.toml", stop_time=1.0, limits={"P_max": 15e5})
    r = cosim.simulate(sc)
    high = _limit_events(r.metadata)["bellow_pressure_high"]
    assert high["count"] == int(np.count_nonzero(r.signals["plant.P"] > 15e5)) > 0
    assert high["peak"] == pytest.approx(r.signals["plant.P"].max()) and high["unit"] == "Pa"
    off = cosim.simulate(workflows.load(sc, limits={"P_max": float("inf")}))
    assert "bellow_pressure_high" not in _limit_events(off.metadata)
    assert off.metadata["limits"]["P_max"] is None  # inf: switched off (strict JSON)


@pytest.mark.integration
def test_strict_makes_a_limit_event_fail_the_run_with_its_results_kept(tmp_path):
    out = tmp_path / "warn"
    assert main(["run", str(BUMP), "--out", str(out), "--quiet"]) == 0  # warnings
    meta = json.loads((out / "metadata.json").read_text())
    assert (
        meta["run"]["status"] == "complete"
        and _limit_events(meta)["bump_stop_exceeded"]["severity"] == "warning"
    )
    text = (out / "report.md").read_text()
    assert (
        "Physical limits (warnings; `strict` makes them faults)" in text
        and "**reached**: bump_stop_exceeded" in text
    )
    n = meta["events"][-1]["samples"]
    count = _limit_events(meta)["bump_stop_exceeded"]["count"]
    assert f"| `bump_stop_samples` | count | {count} of {n} samples ({100 * count / n:.1f} %) |" in text
    assert f"count {count} of {n} samples" in text  # the event's line

    for args, name in ((["--strict"], "flag"), ([], "key")):
        path = BUMP
        if name == "key":
            path = tmp_path / "strict.toml"
            path.write_text(BUMP.read_text().replace('system = "paper-loop.ssd"',
                                                     f'system = "{SCENARIOS}/paper-loop.ssd"') + "\n[limits]\nstrict = true\n")  # fmt: skip
        out = tmp_path / name
        assert main(["run", str(path), "--out", str(out), "--quiet", *args]) == 1
        meta = json.loads((out / "metadata.json").read_text())
        event = _limit_events(meta)["bump_stop_exceeded"]
        assert meta["run"]["status"] == "failed" and not meta["run"]["complete"]
        assert meta["run"]["failed_on"] == "bump_stop_exceeded" and event["severity"] == "fault"
        assert "bump_stop_exceeded" in meta["run"]["error"] and meta["limits"]["strict"] is True
        assert meta["run"]["simulated_until"] == 4.0
        assert len((out / "results.csv").read_text().splitlines()) == 4002  # header and every row: kept whole
        m = json.loads((out / "metrics.json").read_text())
        assert m["complete"] is False and m["bump_stop_samples"] == event["count"]
        assert "FAILED ON A PHYSICAL LIMIT" in (out / "report.md").read_text()
    # a strict run without limit events is not failed (the paper scenario's ISO B road has none)
    iso = workflows.run(SCENARIOS / "iso8608-b-60kmh.toml", stop_time=2.0, limits={"strict": True})
    assert iso.complete and not _limit_events(iso.metadata)
    # the reference fails on them too
    ref = reference.simulate(workflows.load(BUMP, stop_time=1.0, limits={"strict": True}))
    assert not ref.complete and ref.metadata["run"]["failed_on"] == "bump_stop_exceeded"


@pytest.mark.integration
def test_compare_shows_the_limits_reached(tmp_path):
    sc = scenario.load(BUMP).with_changes(stop_time=1.0)
    result = compare.compare(sc, ("passive", "proposed"))
    md = compare.markdown_block(result)
    assert "limits reached [count]" in md and "Limits reached [count]" in compare.conventions()
    for which in ("variants", "reference"):
        m = result[which]["proposed"]
        n, count = m["samples"], m["bump_stop_samples"]
        assert count > 0
        row = next(r for r in compare.table(result, which).splitlines() if r.startswith("| Proposed"))
        assert f"bump stop {count} ({100 * count / n:.1f} %)" in row
    passive = result["variants"]["passive"]  # its bump is one of rebound (the wheel drops behind the bump)
    row = next(r for r in compare.table(result).splitlines() if r.startswith("| Passive"))
    assert f"rebound stop {passive['rebound_stop_samples']} (" in row and "bump stop" not in row
    assert limits.cell({**dict.fromkeys(limits.COUNT_KEYS, 0), "samples": 10}) == "none"
    assert limits.cell({"samples": 10}) == "—"  # not counted (no limits known)


def test_the_limits_take_the_schemas_values_without_validating_them_again(monkeypatch):
    """Loading a scenario validates the plant's and the valve's parameters once (the schema, through their
    dataclasses); the limits' defaults are read from those values, not from dataclasses made again."""
    from pneucosim.fmus.models.plant import PlantParams
    from pneucosim.fmus.models.valve import ValveParams

    made = []
    for cls in (PlantParams, ValveParams):
        post_init = cls.__post_init__
        monkeypatch.setattr(
            cls, "__post_init__", lambda p, f=post_init: (made.append(type(p).__name__), f(p))[1]
        )
    sc = scenario.load(BUMP).with_changes(parameters={"plant": {"z_M": 0.06}}, limits={"P_min": 2e5})
    _, _, params = cosim.load_system(sc, build=False)
    assert sorted(made) == ["PlantParams", "ValveParams"]
    lim = limits.settings(sc.limits, {"plant": limits.PLANT_MODEL, "valve": limits.VALVE_MODEL}, params)[0]
    assert (lim["bump_stop"], lim["P_min"], lim["P_max"]) == (0.06, 2e5, 20e5) and len(made) == 2
