"""``pneucosim tune``: the spec is checked before any work, the robust score penalises what it must, a
tuning is deterministic, and one stopped by a signal resumes where it stood, to the same result."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pneucosim.orchestrator.cli import main
from pneucosim.orchestrator.studies import tune

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "scenarios" / "paper-sine.toml"


def _short(tmp_path: Path, stop: float = 0.2) -> Path:
    text = PAPER.read_text().replace(
        'system = "paper-loop.ssd"', f'system = "{ROOT / "scenarios" / "paper-loop.ssd"}"'
    )
    path = tmp_path / "short.toml"
    path.write_text(text.replace("stop_time = 10.0", f"stop_time = {stop}"))
    return path


@pytest.mark.parametrize(
    "args, said",
    [
        (["--params", "k1,nosuch"], "'nosuch': no default bounds; give low and high"),
        (["--params", "k1,k1"], "a comma-separated list of distinct parameter names"),
        (["--params", "k1", "--budget", "2"], "--budget"),
        ([], "a scenario needs --params"),
        (["--params", "k1", "--workers", "0"], "--workers"),
    ],
)
def test_a_bad_tuning_is_refused_before_any_work(tmp_path, capsys, args, said):
    out = tmp_path / "out"
    assert main(["tune", str(_short(tmp_path)), "--out", str(out), *args]) == 2
    assert said in capsys.readouterr().err
    assert not out.exists()


def test_a_tuning_file_with_unknown_keys_or_empty_bounds_is_refused(tmp_path, capsys):
    base = _short(tmp_path)
    bad = tmp_path / "bad.toml"
    bad.write_text(f'base = "{base.name}"\nbudgit = 9\n[[param]]\nname = "k1"\n')
    assert main(["tune", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "['budgit'] unknown" in capsys.readouterr().err
    bad.write_text(f'base = "{base.name}"\n[[param]]\nname = "k1"\nlow = 5.0\nhigh = 1.0\n')
    assert main(["tune", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "k1: bounds [5.0, 1.0] (log) are empty" in capsys.readouterr().err


def _runs(rms, rtf=0.5, rsd=0.5, guard=0.0, ppf=0, adaptation=0.5):
    return {
        f"run{i}": {
            "rms_acceleration": r,
            "max_rtf": rtf,
            "max_abs_rsd_settled": rsd,
            "guard_fraction": guard,
            "adaptation": adaptation,
            "ppf_violations": ppf,
            "complete": True,
        }
        for i, r in enumerate(rms)
    }


def test_the_robust_score_is_the_worst_run_plus_penalties():
    t = tune.Tuning(PAPER, ())
    assert tune.score(t, _runs([0.2, 0.201, 0.199]))[0] == 0.201  # within the 3 % spread: no penalty
    s, pen = tune.score(t, _runs([0.2, 0.2, 0.25]))  # the reference 25 % off: coupling error, penalised
    assert pen["spread"] == pytest.approx(0.22) and s == pytest.approx(0.25 + 2.2)
    s, pen = tune.score(t, _runs([0.2, 0.2, 0.2], rtf=1.1, guard=0.15))
    assert pen["rtf"] == pytest.approx(0.3) and pen["guard"] == pytest.approx(0.3)
    assert tune.score(t, _runs([0.2, 0.2, 0.2], ppf=3))[1]["ppf"] == 3.0
    # a frozen adaptation (|theta_G| moved 1 % where 5 % is asked) is penalised in every run
    s, pen = tune.score(t, _runs([0.2, 0.2, 0.2], adaptation=0.01))
    assert pen["adaptation"] == pytest.approx(0.12) and s == pytest.approx(0.2 + 1.2)
    assert tune.score(tune.Tuning(PAPER, (), min_adaptation=0.0), _runs([0.2] * 3, adaptation=0.0))[0] == 0.2
    failed = _runs([0.2, 0.2, 0.2])
    failed["run1"]["complete"] = False
    assert tune.score(t, failed)[0] == tune.FAILED


def test_a_tuning_file_needs_only_its_base_and_parameters(tmp_path):
    base = _short(tmp_path)
    spec = tmp_path / "t.toml"
    spec.write_text(
        f'base = "{base.name}"\n[[param]]\nname = "k1"\n[[param]]\nname = "x"\nlow = 1.0\nhigh = 2.0\n'
    )
    with pytest.raises(Exception, match="'x' is not a parameter of controller"):
        tune.load(spec)
    spec.write_text(f'base = "{base.name}"\nmin_adaptation = 0.0\n[[param]]\nname = "k1"\nlog = false\n')
    t = tune.load(spec)
    assert t.base == base.resolve() and t.budget == 200 and t.min_adaptation == 0.0
    assert t.params == (tune.Param("k1", 1.0, 300.0, False),)


def _tune(base: Path, out: Path, *extra) -> list[str]:
    return [
        "tune",
        str(base),
        "--params",
        "k1,omegaG",
        "--budget",
        "8",
        "--workers",
        "1",
        "--out",
        str(out),
        *extra,
    ]


def _evaluations(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "evaluations.jsonl").read_text().splitlines()]


@pytest.mark.integration
def test_a_tuning_is_deterministic_writes_a_scenario_and_resumes_by_replay(tmp_path, capsys):
    base = _short(tmp_path)
    assert main(_tune(base, tmp_path / "a", "--quiet")) == 0
    assert main(_tune(base, tmp_path / "b", "--quiet")) == 0
    a, b = (json.loads((tmp_path / x / "tuning.json").read_text()) for x in "ab")
    assert a["best"] == b["best"] and a["score"] == b["score"] and a["evaluations"] == b["evaluations"] >= 8
    for name, (low, high, _) in (("k1", tune.BOUNDS["k1"]), ("omegaG", tune.BOUNDS["omegaG"])):
        assert low <= a["best"][name] <= high
    assert set(a["runs"]) == {"cosim h=0.001", "cosim h=0.00025", "reference"}
    # the tuned scenario runs, with the tuned values
    capsys.readouterr()
    assert main(["check", str(tmp_path / "a" / "tuned.toml")]) == 0
    from pneucosim.orchestrator.engine import scenario

    sc = scenario.load(tmp_path / "a" / "tuned.toml")
    assert sc.parameters["controller"]["k1"] == a["best"]["k1"]
    # re-run into the same folder: everything is read back, nothing runs
    before = _evaluations(tmp_path / "a")
    assert main(_tune(base, tmp_path / "a")) == 0
    assert _evaluations(tmp_path / "a") == before
    assert "(0 run now)" in capsys.readouterr().err


@pytest.mark.integration
def test_a_tuning_stopped_by_a_signal_resumes_to_the_same_result(tmp_path):
    base = _short(tmp_path, stop=0.3)
    whole = tmp_path / "whole"
    assert main(_tune(base, whole, "--quiet")) == 0
    out = tmp_path / "stopped"
    proc = subprocess.Popen(
        [sys.executable, "-m", "pneucosim.orchestrator.cli", *_tune(base, out, "--quiet")],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        log = out / "evaluations.jsonl"
        if log.exists() and len(log.read_text().splitlines()) >= 3:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode in (0, 130), err
    assert "Traceback" not in err
    if proc.returncode == 130:
        assert len(_evaluations(out)) < len(_evaluations(whole))
    assert main(_tune(base, out, "--quiet")) == 0
    a, b = (json.loads((x / "tuning.json").read_text()) for x in (whole, out))
    assert a["best"] == b["best"] and a["score"] == b["score"]
    assert sorted(r["case"] for r in _evaluations(out)) == sorted(r["case"] for r in _evaluations(whole))
    assert not list(out.glob(".pneucosim.lock"))


@pytest.mark.integration
@pytest.mark.parametrize("mode", ["native", "python"])
def test_the_reference_stops_at_its_step_limit_the_same_every_time(mode):
    """A limit of work, not of time: the same run stops at the same place on every machine."""
    from pneucosim.fmus import native
    from pneucosim.orchestrator.engine import scenario
    from pneucosim.orchestrator.studies import reference

    before = native.mode()
    native.select(mode)
    try:
        sc = scenario.load(PAPER).with_changes(stop_time=1.0)
        full = reference.simulate(sc)
        assert full.complete
        steps = full.metadata["reference"]["rhs_calls"] // 12
        runs = [reference.simulate(sc, max_steps=steps // 2) for _ in range(2)]
        for r in runs:
            assert not r.complete and "reference stopped by its caller" in r.error
        assert runs[0].metadata["reference"]["rhs_calls"] == runs[1].metadata["reference"]["rhs_calls"]
        assert runs[0].metadata["reference"]["rhs_calls"] < full.metadata["reference"]["rhs_calls"]
        assert reference.simulate(sc, max_steps=10 * steps).complete
    finally:
        native.select(before)


def test_a_step_limit_below_what_a_reference_needs_is_refused_or_fails_the_candidate(tmp_path):
    base = _short(tmp_path)
    spec = tmp_path / "t.toml"
    spec.write_text(f'base = "{base.name}"\nmax_reference_steps = 10\n[[param]]\nname = "k1"\n')
    with pytest.raises(Exception, match="max_reference_steps = 10: must be an integer >= 1000"):
        tune.load(spec)
    spec.write_text(f'base = "{base.name}"\nmax_reference_steps = 1000\n[[param]]\nname = "k1"\n')
    assert tune.load(spec).max_reference_steps == 1000


@pytest.mark.parametrize(
    "args, said",
    [
        (["--budget", "0"], "--budget: 1 problem(s):\n  - 0: must be an integer >= 4"),
        (["--seed", str(2**32)], "seed = 4294967296: must be an integer in [0, 4294967295]"),
        (["--seed", "-1"], "seed = -1: must be an integer in [0, 4294967295]"),
    ],
)
def test_a_zero_budget_or_a_seed_beyond_32_bits_is_refused(tmp_path, capsys, args, said):
    """``--budget 0`` once ran the default 200 evaluations; a seed of 2**32 or more would be folded by the
    optimiser's 32-bit generator onto another seed."""
    out = tmp_path / "out"
    assert main(["tune", str(_short(tmp_path)), "--params", "k1", "--out", str(out), *args]) == 2
    assert said in capsys.readouterr().err
    assert not out.exists()
