"""Committed result files change only when a result changed: ``make baseline`` (tests/data) and
``benchmarks/tables.py --record`` (benchmarks/recorded), whatever the wall time of the run that wrote them."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from types import SimpleNamespace

import numpy as np
from pneucosim.orchestrator.studies import regression_baseline

from benchmarks import tables

ROOT = Path(__file__).resolve().parents[2]


def _result(wall_time: float) -> SimpleNamespace:
    t = np.arange(0.0, 0.1 + 1e-12, 1e-3)
    signals = {"time": t, **{name: np.sin(t * (k + 1)) for k, name in enumerate(regression_baseline.SIGNALS)}}
    reference = {"method": "DOP853", "integrator": "pneucosim kernels", "rtol": 1e-10, "rhs_calls": 1234}
    return SimpleNamespace(
        signals=signals,
        scenario=SimpleNamespace(name="paper-sine"),
        metadata={"reference": {**reference, "wall_time": wall_time}},
    )


def test_a_baseline_written_twice_with_another_wall_time_is_byte_identical(tmp_path):
    metrics = {"rms_acceleration": 1.25, "complete": True, "events": []}
    first = regression_baseline.write(_result(0.25), metrics, tmp_path)
    assert sorted(p.name for p in first) == ["paper-sine-reference-metrics.json", "paper-sine-reference.csv"]
    before = {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in first}
    assert regression_baseline.write(_result(7.5), metrics, tmp_path) == []
    assert {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in first} == before  # not even rewritten
    assert (
        "wall_time"
        not in json.loads((tmp_path / "paper-sine-reference-metrics.json").read_text())["reference"]
    )
    # a result that moved is written, and only its file
    changed = regression_baseline.write(_result(0.1), {**metrics, "rms_acceleration": 1.5}, tmp_path)
    assert [p.name for p in changed] == ["paper-sine-reference-metrics.json"]
    signals, meta = regression_baseline.read(tmp_path, "paper-sine")
    assert meta["metrics"]["rms_acceleration"] == 1.5
    np.testing.assert_array_equal(signals["time"], _result(0).signals["time"][::10])


def test_the_committed_baseline_holds_no_wall_time():
    meta = json.loads((ROOT / "tests" / "data" / "paper-sine-reference-metrics.json").read_text())
    assert not set(regression_baseline.NOT_RESULTS) & set(meta["reference"])


def test_record_takes_a_benchmark_run_only_where_its_figures_change(tmp_path):
    recorded, results = tmp_path / "recorded", tmp_path / "results"
    shutil.copytree(tables.RECORDED, recorded)
    results.mkdir()
    for name in tables.BENCHES:  # the same figures, measured another day, raw times a little apart
        data = json.loads((recorded / f"{name}.json").read_text())
        data["machine"]["date"] = "2099-01-01 00:00:00"
        data["machine"]["kernels"] = "native (libpneucosim_kernels-0000000000000000.so)"
        if name == "bench_master":
            runs = data["rows"]["FMI floor (FMUs doing nothing)"]["runs_s"]
            runs[0] *= 1.01
        (results / f"{name}.json").write_text(json.dumps(data))
    before = {p.name: p.read_bytes() for p in recorded.iterdir()}
    assert tables.record(results, recorded) == []
    assert {p.name: p.read_bytes() for p in recorded.iterdir()} == before

    data = json.loads((results / "bench_master.json").read_text())
    data["per_step"]["model work [us]"] += 1.0  # a figure the table shows
    (results / "bench_master.json").write_text(json.dumps(data))
    assert tables.record(results, recorded) == ["bench_master"]
    assert (recorded / "bench_master.json").read_text() == json.dumps(data)
    assert (recorded / "bench_native.json").read_bytes() == before["bench_native.json"]
