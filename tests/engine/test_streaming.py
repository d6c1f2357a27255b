"""Long runs stay flat in memory (issue 24 item 6): what comes after the stepping reads the results file a
block of rows at a time, and gives bit for bit what the signals in memory give. Metrics streamed over blocks
equal those of the whole arrays; a run or a reference whose signals are not kept writes the same
``results.csv`` and ``metrics.json`` as one whose are; figures draw each bucket's min and max.
The peaks themselves are measured by benchmarks/bench_long_run.py, not here."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from pneucosim import read_run, workflows
from pneucosim.orchestrator.engine import recorder, scenario
from pneucosim.orchestrator.studies import metrics, paper_figures, reference

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "scenarios" / "paper-sine.toml"


def _same(a: dict, b: dict) -> None:
    """The same keys in the same order, and the same values bit for bit (NaN equal to NaN)."""
    assert list(a) == list(b)
    for k in a:
        x, y = a[k], b[k]
        assert type(x) is type(y), k
        if isinstance(x, float):
            assert (math.isnan(x) and math.isnan(y)) or x.hex() == y.hex(), (k, x, y)
        else:
            assert x == y, k


def _signals(n: int, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 1e-3
    zs = 0.05 * np.exp(-t) * np.sin(7 * t)
    zs[-3] = 0.01  # leaves the band near the end, then settles
    return {
        "time": t,
        "plant.zddot_s": rng.normal(size=n),
        "plant.RSD": rng.normal(size=n),
        "plant.RTF": rng.normal(size=n),
        "controller.u": rng.normal(size=n) * 100,
        "valve.u_applied": np.clip(rng.normal(size=n) * 100, -10, 10),
        "plant.z_s": zs,
        "controller.ppf_violations": np.cumsum(rng.random(n) < 0.01).astype(float),
        "controller.guard_active": np.zeros(n),
        "controller.e1": rng.normal(size=n),
        "controller.ppf_lower": -np.ones(n),
        "controller.ppf_upper": np.ones(n),
    }


@pytest.mark.parametrize("cut", [1, 2, 17, 4096, 5000])
def test_metrics_streamed_over_blocks_are_those_of_the_whole_signals(cut):
    sig = _signals(9001)
    sig["plant.RTF"][4000] = np.nan  # a NaN is every block's business
    whole = metrics.compute(sig)
    stream = metrics.Stream()
    for start in range(0, 9001, cut):
        stream.feed({k: v[start : start + cut] for k, v in sig.items()})
    _same(whole, stream.result())
    assert stream.samples == 9001 and stream.last_time == sig["time"][-1]


def test_a_settling_time_whose_last_exit_ends_a_block_is_found_in_the_next():
    sig = _signals(3000)
    sig["plant.z_s"][:] = 0.0
    sig["plant.z_s"][1499] = 0.5
    stream = metrics.Stream()
    stream.feed({k: v[:1500] for k, v in sig.items()})
    stream.feed({k: v[1500:] for k, v in sig.items()})
    assert stream.result()["settling_time"] == metrics.compute(sig)["settling_time"] == sig["time"][1500]
    sig["plant.z_s"][-1] = 0.5  # outside at the very end: never settled
    assert metrics.compute(sig)["settling_time"] is None


def test_a_results_file_reads_back_what_was_kept_bit_for_bit(tmp_path):
    sig = _signals(10_000)
    names = [n for n in sig if n != "time"]
    reference.write_csv(tmp_path / "results.csv", sig, names)
    rf = recorder.ResultsFile(tmp_path / "results.csv", names, 10_000)
    assert list(rf) == list(sig) and "plant.z_s" in rf and "nothing" not in rf
    assert rf["plant.z_s"].tobytes() == sig["plant.z_s"].tobytes()
    blocks = list(rf.blocks(["time", "plant.RSD", "nothing"], rows=3000))
    assert [len(b["time"]) for b in blocks] == [3000, 3000, 3000, 1000] and set(blocks[0]) == {
        "time",
        "plant.RSD",
    }
    _same(metrics.compute(rf), metrics.compute(sig))
    some = read_run_signals(tmp_path, ["plant.RSD", "nothing"])
    assert list(some) == ["time", "plant.RSD"] and some["plant.RSD"].tobytes() == sig["plant.RSD"].tobytes()


def read_run_signals(folder: Path, names) -> dict:
    (folder / "metadata.json").write_text("{}")
    return read_run(folder, signals=names).signals


def test_read_run_of_chosen_signals_leaves_out_a_row_a_kill_cut_short(tmp_path):
    sig = _signals(20)
    reference.write_csv(tmp_path / "results.csv", sig, [n for n in sig if n != "time"])
    with open(tmp_path / "results.csv", "a") as f:
        f.write("0.02,1.5,")
    some = read_run_signals(tmp_path, ["plant.z_s"])
    assert len(some["time"]) == 20 and some["plant.z_s"].tobytes() == sig["plant.z_s"].tobytes()
    assert len(read_run(tmp_path).signals["time"]) == 20


def test_figures_draw_each_buckets_min_and_max():
    n = 100_001
    t = np.arange(n) * 1e-3
    y = np.sin(t)
    y[54_321], y[77_777] = 9.0, -9.0  # one-sample peaks
    lines = paper_figures.decimated({"time": t, "plant.z_s": y, "plant.RSD": y})
    tl, yl = lines["plant.z_s"]
    assert len(tl) <= paper_figures.MAX_POINTS and np.all(np.diff(tl) >= 0)
    assert yl.max() == 9.0 and yl.min() == -9.0 and set(lines) == {"plant.z_s", "plant.RSD"}
    short = paper_figures.decimated({"time": t[:100], "plant.z_s": y[:100]})
    assert short["plant.z_s"][1] is not None and len(short["plant.z_s"][1]) == 100


@pytest.mark.integration
def test_a_run_not_kept_in_memory_writes_the_same_files(tmp_path, monkeypatch):
    """The same 2 s paper run with its signals in memory and streamed from results.csv (the 4 MiB limit
    set to 0): results.csv, metrics.json, events and the report's table the same."""
    sc = scenario.load(PAPER).with_changes(stop_time=2.5)
    kept = workflows.run(sc, out=tmp_path / "kept")
    monkeypatch.setattr(recorder, "MEMORY_LIMIT", 0)
    streamed = workflows.run(sc, out=tmp_path / "streamed")
    assert isinstance(streamed.signals, recorder.ResultsFile) and isinstance(kept.signals, dict)
    for name in ("results.csv", "metrics.json"):
        assert (tmp_path / "kept" / name).read_bytes() == (tmp_path / "streamed" / name).read_bytes(), name
    assert kept.metadata["events"] == streamed.metadata["events"]

    def table(folder):
        return [line for line in (folder / "report.md").read_text().splitlines() if "wall time" not in line]

    assert table(tmp_path / "kept") == table(tmp_path / "streamed")
    assert "2501 samples" in repr(streamed)


@pytest.mark.integration
def test_a_reference_not_kept_in_memory_writes_the_same_files(tmp_path, monkeypatch):
    """The reference with its states spilled to a file and its signals not kept: the same bits."""
    sc = scenario.load(PAPER).with_changes(stop_time=2.0)
    kept = reference.simulate(sc, out_dir=tmp_path / "kept", keep=True)
    monkeypatch.setattr(recorder, "MEMORY_LIMIT", 0)
    seen = []
    spilled = reference.simulate(sc, out_dir=tmp_path / "spilled", keep=False, observe=seen.append)
    assert isinstance(spilled.signals, recorder.ResultsFile)
    assert (tmp_path / "kept" / "results.csv").read_bytes() == (
        tmp_path / "spilled" / "results.csv"
    ).read_bytes()
    assert sorted(p.name for p in (tmp_path / "spilled").iterdir()) == ["metadata.json", "results.csv"]
    assert np.concatenate([b["time"] for b in seen]).tobytes() == kept.signals["time"].tobytes()
    _same(metrics.compute(spilled.signals), metrics.compute(kept.signals))
    for name in sc.record:
        got = np.concatenate([b[name] for b in seen])
        assert got.dtype == kept.signals[name].dtype and got.tobytes() == kept.signals[name].tobytes(), name
    assert json.loads((tmp_path / "spilled" / "metadata.json").read_text())["run"]["complete"]
