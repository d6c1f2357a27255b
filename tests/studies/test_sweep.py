"""Sweeps on Dask: a small grid on a 2-worker LocalCluster equals the same cases run serially, a failing
case is recorded while the rest complete, and a re-run resumes; sweep files are fuzzed like scenarios."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st
from pneucosim.orchestrator.cli import main
from pneucosim.orchestrator.studies import sweep as sw

from tests import same_bits
from tests.cli.test_fuzz import CASES, _check, to_toml

pytestmark = pytest.mark.integration
ROOT = Path(__file__).resolve().parents[2]
SWEEP = f"""base = "{(ROOT / "scenarios" / "iso8608-b-60kmh.toml").as_posix()}"
stop_time = 0.2
metrics = ["rms_acceleration", "max_abs_rsd", "rms_command"]

[[axis]]
name = "mass"
parameter = "plant.m_s0"
values = [450.0, 650.0, -1.0]

[[axis]]
name = "controller"
parameter = "controller.variant"
values = ["passive", "backstepping"]
"""


def _serial(sweep) -> list[dict]:
    """The same cases in this process, one after another: the reference for the distributed run."""
    axes = [(a.name, a.component, a.parameter) for a in sweep.axes]
    p = sw.payload(sweep)
    return [sw.run_case(p, c, axes, list(sweep.metrics), sweep.stop_time) for c in sweep.cases()]


def test_distributed_sweep_equals_serial_records_failures_and_resumes(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(SWEEP)
    sweep = sw.load(path)
    out = tmp_path / "out"
    rows = sw.run(sweep, out, workers=2)
    assert len(rows) == 6
    failed = [r for r in rows if r["status"] == "failed"]
    assert len(failed) == 2 and all("PlantParams.m_s0 = -1.0: must be > 0" in r["error"] for r in failed)
    assert all(r["status"] == "ok" for r in rows if r["mass"] != -1.0)
    serial = {r["case"]: r for r in _serial(sweep)}
    for r in rows:
        for m in sweep.metrics:
            assert r.get(m) == serial[r["case"]].get(m), (r, serial[r["case"]])  # bit-identical in a worker
    assert (out / "sweep.csv").read_text().count("\n") == 7
    assert (out / "rms_acceleration_vs_axes.png").is_file()
    before = (out / "cases.jsonl").read_text()
    # resume: drop two finished cases from the log, as if interrupted; only those two run again
    lines = before.splitlines()
    (out / "cases.jsonl").write_text("\n".join(lines[:4]) + "\n")
    again = sw.run(sweep, out, workers=2)
    after = (out / "cases.jsonl").read_text().splitlines()
    assert len(after) == 6 and after[:4] == lines[:4]
    assert sorted(r["case"] for r in again) == sorted(r["case"] for r in rows)
    # and a complete folder runs nothing at all
    sw.run(sweep, out, workers=2)
    assert (out / "cases.jsonl").read_text().splitlines() == after


def test_sweep_command_and_grid_monte_carlo_cases(tmp_path, capsys):
    path = tmp_path / "mc.toml"
    text = SWEEP.replace(
        "values = [450.0, 650.0, -1.0]", 'distribution = {kind = "uniform", low = 450.0, high = 650.0}'
    )
    path.write_text(text.replace("stop_time = 0.2", 'stop_time = 0.2\nmode = "both"\nsamples = 2\nseed = 3'))
    sweep = sw.load(path)
    cases = sweep.cases()
    assert len(cases) == 4 and len({c["case"] for c in cases}) == 4
    assert cases == sw.load(path).cases()  # seeded: the same draws every time
    assert main(["sweep", str(path), "--workers", "1", "--out", str(tmp_path / "o"), "--quiet"]) == 0
    assert json.loads((tmp_path / "o" / "cases.jsonl").read_text().splitlines()[0])["status"] == "ok"
    assert (tmp_path / "o" / "rms_acceleration_distribution.png").is_file()


BASE_SWEEP = {
    "base": "base.toml",
    "stop_time": 0.1,
    "metrics": ["rms_acceleration"],
    "axis": [{"name": "m", "parameter": "plant.m_s0", "values": [500.0, 600.0]}],
}
junk = st.one_of(
    st.integers(-5, 5),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
    st.booleans(),
    st.lists(st.integers(-2, 2), max_size=3),
    st.builds(dict),  # a fresh table per draw: a shared {} would be mutated by later draws
    st.sampled_from(
        [
            "grid",
            "monte-carlo",
            "both",
            "plant.m_s0",
            "tyre.k",
            "uniform",
            "normal",
            "rms_acceleration",
            "bogus",
            "base.toml",
            -1.0,
            0.0,
        ]
    ),
)


@st.composite
def sweep_files(draw):
    top = {k: v for k, v in BASE_SWEEP.items() if k != "axis"}
    axis = dict(BASE_SWEEP["axis"][0])
    for _ in range(draw(st.integers(1, 4))):
        table = top if draw(st.booleans()) else axis
        key = draw(st.sampled_from(sorted(table) + ["mode", "samples", "seed", "range", "distribution", "x"]))
        if draw(st.booleans()) and key in table:
            table.pop(key)
        else:
            table[key] = draw(junk)
    text = to_toml(top)
    if draw(st.integers(0, 9)):  # now and then no axis at all
        text += "\n\n[[axis]]\n" + to_toml({k: v for k, v in axis.items() if not isinstance(v, dict)})
        text += "".join(f"\n{k} = {{}}" for k, v in axis.items() if isinstance(v, dict))
    return text


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("fuzz_sweep")
    scen = (
        (ROOT / "scenarios" / "paper-sine.toml")
        .read_text()
        .replace(
            'system = "paper-loop.ssd"', f'system = "{(ROOT / "scenarios" / "paper-loop.ssd").as_posix()}"'
        )
    )
    (tmp / "base.toml").write_text(scen)
    (tmp / "loop.ssd").write_text("")
    return tmp


@CASES
@given(text=st.one_of(sweep_files(), st.text(max_size=120)))
def test_sweep_files_fuzzed(sweep_dir, text):
    _check(sweep_dir, text)


@pytest.mark.integration
def test_the_shipped_sweep_gives_the_recorded_table(tmp_path):
    """``pneucosim sweep scenarios/sweep-mass-road.toml`` on 2 workers: the table recorded before the sweep
    module was split (where it was recorded), and every case ok."""
    out = tmp_path / "sweep"
    assert main(["sweep", str(ROOT / "scenarios" / "sweep-mass-road.toml"), "--out", str(out), "--workers", "2",
                 "--quiet"]) == 0  # fmt: skip
    if same_bits.platform_gap() is None:
        want = same_bits.recorded()["sweep_csv_sha256_without_wall_time"]["sweep-mass-road"]
        assert same_bits.sweep_digest(out / "sweep.csv") == want
