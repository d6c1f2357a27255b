"""Reports for people: every metric with its unit, one sign convention (reduction vs passive, positive is
better), "never" for a settling time a run does not show, counts with their fractions, and the passive
baseline beside a controlled run in ``report.md``."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from pneucosim.fmus.numerics.integrators import substeps
from pneucosim.orchestrator.engine import scenario
from pneucosim.orchestrator.studies import (
    compare,
    compare_claims,
    cosim,
    metric_labels,
    metrics,
    models,
    reference,
    report,
)

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "scenarios" / "paper-sine.toml"


def test_every_metric_a_report_shows_has_a_label_and_a_unit():
    keys = set(metrics.NAMES) | {k for k, _ in compare.COLUMNS}
    missing = sorted(k for k in keys if k not in metric_labels.METRICS)
    assert not missing, f"no label and unit in metric_labels.METRICS: {missing}"
    for key in keys:
        d = metric_labels.METRICS[key]
        assert d.label and d.short and d.unit, key
    assert metric_labels.METRICS["rms_acceleration"].unit == "m/s²"
    assert metric_labels.METRICS["settling_time"].unit == "s"
    assert metric_labels.METRICS["max_abs_command"].unit == "V"


def test_reduction_vs_passive_is_positive_where_lower():
    assert metric_labels.reduction(0.5, 1.0) == pytest.approx(50.0)
    assert metric_labels.reduction(1.2, 1.0) == pytest.approx(-20.0)
    assert metric_labels.reduction(1.0, 0.0) is None and metric_labels.reduction(None, 1.0) is None
    assert "positive means lower" in metric_labels.REDUCTION_RULE


def test_a_settling_time_needs_the_hold_before_the_end():
    t = np.arange(0, 10.001, 1e-3)
    late = np.where(t < 9.973, 0.01 * np.cos(2 * np.pi * t), 0.0)  # enters the band 27 ms before the end
    raw = metrics.settling_time(t, late, metrics.SETTLE_BAND)
    assert raw == pytest.approx(9.973, abs=1e-3)  # metrics.json's value, unchanged
    assert metrics.settled(raw, float(t[-1])) is None
    early = 0.05 * np.exp(-3 * t)
    raw = metrics.settling_time(t, early, metrics.SETTLE_BAND)
    assert metrics.settled(raw, float(t[-1])) == raw
    assert metrics.settled(None, 10.0) is None
    assert metrics.settled(9.0, 10.0) == 9.0 and metrics.settled(9.001, 10.0) is None


def _variant(rms, u, settle=None):
    return {
        "rms_acceleration": rms,
        "rms_command": u,
        "max_abs_rsd": 1.25,
        "max_abs_rsd_after_2s": 0.6,
        "max_rtf": 0.4,
        "settling_time": settle,
        "end_time": 10.0,
        "ppf_violations": 40,
        "count_totals": {"ppf_violations": (40000, "controller sub-steps")},
        "ppf_violations_sampled": 0,
        "complete": True,
    }


def _comparison():
    runs = {
        "passive": _variant(1.0, 0.0),
        "backstepping": _variant(0.6, 3.0),
        "back_cfc": _variant(2.0, 9e3),
        "back_ppf": _variant(0.5, 12.0, settle=1.36),
        "proposed": _variant(1.2, 500.0, settle=9.973),
    }
    compare._reductions(runs)
    return {"scenario": "s", "description": "d", "algorithm": "jacobi", "step": 1e-3, "variants": runs}


def test_comparison_tables_carry_units_one_sign_convention_never_and_fractions():
    result = _comparison()
    block = compare.markdown_block(result)
    assert metric_labels.REDUCTION_RULE in block
    head = compare.table(result).splitlines()[0]
    titles = [c.strip() for c in head.strip("|").split("|")][1:]
    assert all(re.search(r"\[[^]]+\]$", c) for c in titles), titles
    assert "reduction vs passive [%]" in titles
    rows = {r.split("|")[1].strip(): r for r in compare.table(result).splitlines()[2:]}
    cells = {k: [c.strip() for c in r.strip("|").split("|")] for k, r in rows.items()}
    col = titles.index("reduction vs passive [%]") + 1
    settle = titles.index("abs z_s < 1 mm from [s]") + 1
    ppf = titles.index("PPF violations [count]") + 1
    assert cells["Back-PPF"][col] == "+50.0" and cells["Proposed (Table 2)"][col] == "-20.0"
    assert cells["Back-PPF"][settle] == "1.36" and cells["Proposed (Table 2)"][settle] == "never"
    assert cells["Proposed (Table 2)"][ppf] == "40 (0.1 %)"
    claim = next(
        r
        for r in compare_claims.claims(result).splitlines()
        if r.startswith("| RMS body acceleration, proposed")
    )
    paper, ours = [c.strip() for c in claim.strip("|").split("|")][1:3]
    assert paper == "+70.6 % (lower than passive)"
    assert ours.startswith("-20.0 % (higher than passive)")
    assert "positive where the RMS body acceleration is lower" in compare_claims.claims(result)


def _cells(text: str, key: str) -> list[str]:
    row = next(r for r in text.splitlines() if f"| `{key}` |" in r)
    return [c.strip() for c in row.strip("|").split("|")]


@pytest.mark.integration
def test_run_report_puts_the_passive_baseline_units_and_fractions_beside_the_run(tmp_path):
    sc = scenario.load(PAPER).with_changes(stop_time=3.0)
    result = cosim.simulate(sc)
    m = metrics.compute(result.signals)
    m["settling_time"] = 2.973  # the run's band entry 27 ms before its end: not settled
    text = report.run_report(result, m, tmp_path).read_text()
    assert metric_labels.REDUCTION_RULE in text
    assert "| metric | key in metrics.json | unit | this run | passive (monolithic reference) |" in text
    assert 'controller variant "passive", solved by the monolithic reference' in text
    passive = metrics.compute(reference.simulate(models.variant_scenario(sc, "passive")).signals)
    label, _, unit, ours, theirs, red = _cells(text, "rms_acceleration")
    assert (label, unit) == ("RMS body acceleration", "m/s²")
    assert ours == f"{m['rms_acceleration']:.4g}" and theirs == f"{passive['rms_acceleration']:.4g}"
    assert red == f"{100 * (1 - m['rms_acceleration'] / passive['rms_acceleration']):+.1f}"
    assert _cells(text, "max_abs_command")[2] == "V"
    assert _cells(text, "settling_time")[3] == "never"
    assert "2.973 s here" in text
    total = round(3.0 / sc.step) * substeps(sc.step, 2.5e-4)
    guard = m["guard_active"]
    assert 0 < guard < total
    want = f"{guard} of {total} controller sub-steps ({100 * guard / total:.1f} %)"
    assert _cells(text, "guard_active")[3] == want
    assert f"count {want}" in text  # the event's line too


@pytest.mark.integration
def test_a_passive_run_has_no_baseline_beside_it(tmp_path):
    sc = models.variant_scenario(scenario.load(PAPER).with_changes(stop_time=1.0), "passive")
    result = reference.simulate(sc)
    text = report.run_report(result, metrics.compute(result.signals), tmp_path).read_text()
    assert "This run is the passive car" in text and "passive (monolithic reference)" not in text
    assert _cells(text, "rms_acceleration")[2] == "m/s²"
    samples = len(result.signals["time"])
    assert _cells(text, "guard_active")[3] == f"0 of {samples - 1} output intervals (0.0 %)"


@pytest.mark.integration
@pytest.mark.parametrize(
    "algorithm, rate, extrapolation", [("jacobi", 2, "linear"), ("gauss-seidel", 1, "zoh")]
)
def test_the_guard_count_is_out_of_the_controller_sub_steps(algorithm, rate, extrapolation):
    """The fraction of sub-steps the report gives is the fraction of time the controller's own clock of the
    guard (``guard_active_time``, each sub-step's length) gives."""
    base = scenario.load(PAPER)
    sc = base.with_changes(
        stop_time=1.0,
        step=1e-3,  # 1000 steps (paper-sine ships 0.125 ms)
        algorithm=algorithm,
        extrapolation=extrapolation,
        rates={"controller": rate} if rate > 1 else {},
        record=(*base.record, "controller.guard_active_time"),
    )
    result = cosim.simulate(sc)
    total, what = report.count_totals(result)["guard_active"]
    assert what == "controller sub-steps"
    assert total == (1000 // rate) * substeps(rate * sc.step, 2.5e-4)
    count, seconds = (
        result.signals["controller.guard_active"][-1],
        result.signals["controller.guard_active_time"][-1],
    )
    assert count > 0
    assert count / total == pytest.approx(seconds / 1.0, rel=1e-9)
