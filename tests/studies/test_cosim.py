"""The paper loop co-simulated end to end: the run command's files, orderings,
determinism, failure handling, and that every FMU instance is freed."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy.util import read_csv
from pneucosim.orchestrator.cli import main
from pneucosim.orchestrator.engine import scenario
from pneucosim.orchestrator.engine.fmi import FmuSlave
from pneucosim.orchestrator.studies import cosim

pytestmark = pytest.mark.integration
ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "scenarios" / "paper-sine.toml"


def test_run_command_writes_results_metrics_metadata_and_report(tmp_path):
    out = tmp_path / "run"
    assert main(["run", str(PAPER), "--out", str(out), "--quiet"]) == 0
    for name in (
        "results.csv",
        "metrics.json",
        "metadata.json",
        "report.md",
        "displacement.png",
        "acceleration.png",
        "rsd.png",
        "rtf.png",
        "voltage.png",
    ):
        assert (out / name).is_file(), name
    res = read_csv(out / "results.csv")
    assert res["time"][-1] == 10.0 and len(res) == 10001
    m = json.loads((out / "metrics.json").read_text())
    for key in (
        "rms_acceleration",
        "rms_acceleration_after_2s",
        "max_abs_rsd",
        "max_rtf",
        "rms_command",
        "max_abs_command",
        "ppf_violations",
        "settling_time",
    ):
        assert key in m
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["run"]["complete"] and meta["master"]["algorithm"] == "jacobi" and meta["versions"]["fmpy"]
    assert "![voltage](voltage.png)" in (out / "report.md").read_text()
    assert FmuSlave.live == []


def test_gauss_seidel_differs_from_jacobi_and_converges_to_the_same_limit():
    base = scenario.load(ROOT / "scenarios" / "paper-sine-backstepping.toml").with_changes(
        stop_time=2.0, record=("plant.z_s", "controller.u"), extrapolation="zoh"
    )
    diffs = []
    for h in (2e-3, 1e-3, 5e-4):
        runs = {
            alg: cosim.simulate(base.with_changes(step=h, output_interval=2e-3, algorithm=alg)).signals
            for alg in ("jacobi", "gauss-seidel")
        }
        diffs.append(np.max(np.abs(runs["jacobi"]["plant.z_s"] - runs["gauss-seidel"]["plant.z_s"])))
    assert diffs[0] > 0
    # both are first-order methods that differ by O(h): halving h halves their difference
    assert diffs[1] < 0.7 * diffs[0] and diffs[2] < 0.7 * diffs[1]


def test_two_runs_give_bit_identical_results(tmp_path):
    sc = scenario.load(PAPER).with_changes(stop_time=2.0)
    cosim.simulate(sc, out_dir=tmp_path / "a")
    cosim.simulate(sc, out_dir=tmp_path / "b")
    assert (tmp_path / "a" / "results.csv").read_bytes() == (tmp_path / "b" / "results.csv").read_bytes()


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def test_fmu_failure_keeps_results_and_names_instance_call_time(tmp_path):
    sc = _write(
        tmp_path / "collapse.toml",
        f"""
system = "{(ROOT / "scenarios" / "paper-loop.ssd").as_posix()}"
[experiment]
stop_time = 1.0
[parameters.plant]
z_s_init = -0.17
zdot_s_init = -3.0
pressure_init = "absolute"
P_init = 101325.0
[parameters.controller]
variant = "passive"
""",
    )
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "pneucosim.orchestrator.cli", "run", str(sc), "--out", str(out), "--quiet"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert proc.returncode == 1, proc.stderr
    assert "plant: fmi2DoStep returned fmi2Discard at t = " in proc.stderr
    assert "bellow collapsed at t = " in proc.stderr and "Traceback" not in proc.stderr
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["run"]["complete"] is False and "fmi2DoStep" in meta["run"]["error"]
    res = read_csv(out / "results.csv")
    assert 1 <= len(res) < 1001 and np.all(np.isfinite(res["plant.P"]))
    assert "INCOMPLETE RUN" in (out / "report.md").read_text()


@pytest.mark.parametrize(
    "text, fragments",
    [
        (
            "system = 'paper-loop.ssd'\n[master]\nstep = -1\nalgorithm = 'rk4'\nbogus = 1\n",
            [
                "master.step = -1: must be > 0",
                "master.algorithm = 'rk4': must be one of jacobi, gauss-seidel",
                "master.bogus: unknown key",
            ],
        ),
        (
            "system = 'paper-loop.ssd'\n[parameters.plant]\nm_s0 = -5.0\n[parameters.tyre]\nk = 1\n",
            ["PlantParams.m_s0 = -5.0: must be > 0", "parameters.tyre: no component 'tyre'"],
        ),
        (
            "system = 'paper-loop.ssd'\n[output]\nvariables = ['plant.nothing']\n",
            ["'plant.nothing' is not a Real output of plant"],
        ),
        ("system = = 1", ["not valid TOML"]),
        ("system = 'missing.ssd'\n", ["no such file"]),
    ],
)
def test_bad_scenarios_exit_2_with_every_problem(tmp_path, capsys, text, fragments):
    path = _write(tmp_path / "bad.toml", text)
    (tmp_path / "paper-loop.ssd").write_text(
        (ROOT / "scenarios" / "paper-loop.ssd")
        .read_text()
        .replace("../fmus/build/", (ROOT / "fmus" / "build").as_posix() + "/")
    )
    assert main(["run", str(path), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert str(path) in err
    for f in fragments:
        assert f in err, err


def test_in_process_pure_models_reproduce_the_cosimulation_bit_for_bit():
    """The FMU wrappers add nothing: the same pure functions stepped in the master's Jacobi order, without
    FMI, give the co-simulation's numbers exactly (also the yardstick of benchmarks/bench_master.py)."""
    from pneucosim.orchestrator.studies import inprocess

    # inprocess holds inputs and records every step: at 1 ms, the output interval
    sc = scenario.load(PAPER).with_changes(stop_time=1.0, step=1e-3, extrapolation="zoh")
    ours = cosim.simulate(sc).signals
    pure = inprocess.run(sc)
    for name in ("plant.z_s", "controller.u", "plant.P", "valve.mdot"):
        np.testing.assert_array_equal(pure[name], ours[name], err_msg=name)


def test_ctrl_c_stops_at_a_communication_point_and_keeps_results(tmp_path):
    import signal
    import time

    out = tmp_path / "out"
    long = tmp_path / "long.toml"  # 30 s: seconds of stepping left when the signal comes, on any machine
    long.write_text(PAPER.read_text().replace('system = "paper-loop.ssd"', f'system = "{PAPER.parent}/paper-loop.ssd"')
                    .replace("stop_time = 10.0", "stop_time = 30.0"))  # fmt: skip
    proc = subprocess.Popen(
        [sys.executable, "-m", "pneucosim.orchestrator.cli", "run", str(long), "--out", str(out), "--quiet"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    results = out / "results.csv"
    for _ in range(1200):  # wait until the stepping has started (the recorder has written rows)
        if results.exists() and results.stat().st_size > 100_000:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted at t = " in err and "Traceback" not in err
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["run"]["complete"] is False
    res = read_csv(out / "results.csv")
    assert 1 < len(res) < 30001


def test_compare_with_a_variant_that_stops_is_a_comparison_and_says_so(tmp_path, capsys):
    """Back-CFC exhausts the bellow at 1 ms with its command extrapolated (docs/results.md): its row is
    marked, a warning names the fault, and the command's result (the comparison) is written: exit 0."""
    from pneucosim.orchestrator.cli import main

    text = PAPER.read_text().replace(
        'system = "paper-loop.ssd"', f'system = "{PAPER.parent / "paper-loop.ssd"}"'
    )
    ramp = tmp_path / "ramp.toml"
    ramp.write_text(
        re.sub(r"^step = .*$", 'step = 1e-3\nextrapolate = { "valve.u" = "linear" }', text, flags=re.M)
    )
    out = tmp_path / "cmp"
    code = main(["compare", str(ramp), "--variants", "passive,back_cfc", "--no-reference", "--out", str(out),
                 "--quiet"])  # fmt: skip
    captured = capsys.readouterr()
    assert code == 0
    assert (
        "warning: back_cfc: its co-simulation stopped (plant: fmi2DoStep returned fmi2Discard" in captured.err
    )
    assert "| Back-CFC (incomplete) |" in (out / "comparison.md").read_text()


def test_the_engine_builds_nothing_the_studies_build_before_it(monkeypatch):
    """``engine.simulate`` runs the FMUs as they are; ``cosim.simulate`` builds pneucosim's first."""
    from pneucosim.fmus.wrappers import builder, native_build
    from pneucosim.orchestrator.engine import cosimulation as engine
    from pneucosim.orchestrator.studies.counter_events import CounterEvents

    sc = cosim.load(PAPER).with_changes(stop_time=0.05)
    calls = []

    def refuse(*args, **kwargs):
        calls.append(args)
        raise RuntimeError("no build here")

    monkeypatch.setattr(builder, "ensure_built", refuse)
    monkeypatch.setattr(native_build, "ensure_built", refuse)
    r = engine.simulate(sc, domain=cosim.DOMAIN, observers=(CounterEvents(),))
    assert r.complete and not calls
    with pytest.raises(RuntimeError, match="no build here"):
        cosim.simulate(sc)
    assert calls
    assert cosim.simulate(sc, build=False).signals["plant.z_s"].tobytes() == r.signals["plant.z_s"].tobytes()


def test_the_controller_counters_are_events_read_at_the_recorders_points():
    """``CounterEvents`` keeps the points the recorder keeps (every ``every``-th): the first recorded time a
    counter is above 0 and its last recorded value; a counter that stays 0 is no event."""
    from pneucosim.orchestrator.studies.counter_events import CounterEvents

    obs = CounterEvents()
    obs.bind({"plant.z_s": 0, "ctl.ppf_violations": 1, "ctl.guard_active": 2}, 2)
    for n, (v, g) in enumerate([(0, 0), (1, 0), (1, 0), (2, 0), (5, 0)]):
        obs.observe(n, 0.1 * n, np.array([0.0, v, g], dtype=float))
    # n = 1 is not recorded (every 2): the first recorded violation is at n = 2
    assert obs.events() == [{"event": "ppf_bound_violated", "instance": "ctl", "first_time": 0.2, "count": 5,
                             "note": "controller sub-steps that started in this condition"}]  # fmt: skip
