"""``pneucosim tune``: the spec is checked before any work, the robust score penalises what it must, a
tuning is deterministic, and one stopped by a signal resumes where it stood, to the same result."""

from __future__ import annotations

import json
import math
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pneucosim.orchestrator.cli import main
from pneucosim.orchestrator.engine.errors import ScenarioError
from pneucosim.orchestrator.studies import tune, tune_score

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "scenarios" / "paper-sine.toml"


def _short(tmp_path: Path, stop: float = 0.2) -> Path:
    text = PAPER.read_text().replace(
        'system = "paper-loop.ssd"', f'system = "{ROOT / "scenarios" / "paper-loop.ssd"}"'
    )
    # at the 1 ms a tuning's base runs at (the shipped paper-sine holds its command at 0.125 ms)
    text = re.sub(r"^step = .*$", "step = 1e-3", text, flags=re.M)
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
    assert "budgit: unknown key (allowed: base, budget," in capsys.readouterr().err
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
    assert tune_score.score(t, _runs([0.2, 0.201, 0.199]))[0] == 0.201  # within the 3 % spread: no penalty
    s, pen = tune_score.score(t, _runs([0.2, 0.2, 0.25]))  # the reference 25 % off: coupling error, penalised
    assert pen["spread"] == pytest.approx(0.22) and s == pytest.approx(0.25 + 2.2)
    s, pen = tune_score.score(t, _runs([0.2, 0.2, 0.2], rtf=1.1, guard=0.15))
    assert pen["rtf"] == pytest.approx(0.3) and pen["guard"] == pytest.approx(0.3)
    assert tune_score.score(t, _runs([0.2, 0.2, 0.2], ppf=3))[1]["ppf"] == 3.0
    # a frozen adaptation (|theta_G| moved 1 % where 5 % is asked) is penalised in every run
    s, pen = tune_score.score(t, _runs([0.2, 0.2, 0.2], adaptation=0.01))
    assert pen["adaptation"] == pytest.approx(0.12) and s == pytest.approx(0.2 + 1.2)
    assert (
        tune_score.score(tune.Tuning(PAPER, (), min_adaptation=0.0), _runs([0.2] * 3, adaptation=0.0))[0]
        == 0.2
    )
    failed = _runs([0.2, 0.2, 0.2])
    failed["run1"]["complete"] = False
    assert tune_score.score(t, failed)[0] == tune_score.FAILED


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
    from pneucosim.fmus.numerics import native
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
    with pytest.raises(
        Exception, match=r"max_reference_steps = 10: must be an integer in \[1000, 1000000000\]"
    ):
        tune.load(spec)
    spec.write_text(f'base = "{base.name}"\nmax_reference_steps = 1000\n[[param]]\nname = "k1"\n')
    assert tune.load(spec).max_reference_steps == 1000


@pytest.mark.parametrize(
    "args, said",
    [
        (
            ["--budget", "0"],
            "pneucosim tune: 1 problem(s):\n  - --budget = 0: must be an integer in [4, 1000000]",
        ),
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


# ---- tuning files validated as scenario and sweep files are (#24 item 4) --------------------------------
_K1 = '[[param]]\nname = "k1"\n'


@pytest.mark.parametrize(
    "body, said",
    [
        # once tracebacks
        ('[[param]]\nname = "k1"\nlow = "abc"\n', "param[0].low = 'abc': must be a finite number"),
        ("param = 5\n", "param = 5: needs at least one [[param]] table"),
        (
            '[[param]]\nname = "variant"\nlow = 1.0\nhigh = 2.0\n',
            "param[0]: 'variant' is a String parameter of controller: only Real parameters are tuned",
        ),
        # once accepted
        ('[[param]]\nname = "k1"\nlog = "no"\n', "param[0].log = 'no': must be true or false"),
        (
            '[[param]]\nname = "k1"\nlwo = 2.0\n',
            "param[0].lwo: unknown key (allowed: high, log, low, name, start)",
        ),
        (_K1 + _K1, "param[1].name = 'k1': 'k1' is tuned twice"),
        ("max_spread = nan\n" + _K1, "max_spread = nan: must be a finite number >= 0"),
        ("min_adaptation = -1\n" + _K1, "min_adaptation = -1: must be a finite number >= 0"),
        ('reference = "no"\n' + _K1, "reference = 'no': must be true or false"),
        ("finer = 0\n" + _K1, "finer = 0: must be an integer in [2, 1000]"),
        ("finer = 3\n" + _K1, "finer = 3: the finer run's step 0.001/3 s does not suit short.toml"),
        ("max_guard_fraction = 1.5\n" + _K1, "max_guard_fraction = 1.5: must be a finite number in [0, 1]"),
        ("budget = 1e9\n" + _K1, "budget = 1000000000.0: must be an integer in [4, 1000000]"),
        ("budget = true\n" + _K1, "budget = True: must be an integer in [4, 1000000]"),
        ("[param]\nname = 'k1'\n", "param = {'name': 'k1'}: needs at least one [[param]] table"),
    ],
)
def test_a_bad_tuning_file_is_refused_by_tune_and_check_before_any_folder(tmp_path, capsys, body, said):
    base = _short(tmp_path)
    spec = tmp_path / "t.toml"
    spec.write_text(f'base = "{base.name}"\n{body}')
    out = tmp_path / "out"
    assert main(["tune", str(spec), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"pneucosim: error: {spec}: 1 problem(s):" in err and said in err, err
    assert "Traceback" not in err
    assert not out.exists()
    assert main(["check", str(spec)]) == 2
    assert said in capsys.readouterr().err


def test_every_problem_of_a_tuning_file_is_listed_at_once(tmp_path):
    base = _short(tmp_path)
    spec = tmp_path / "t.toml"
    spec.write_text(
        f'base = "{base.name}"\nbudgit = 9\nseed = -1\nfiner = 7\nreference = 1\n'
        '[[param]]\nname = "k1"\nlog = "no"\n[[param]]\nname = "nosuch"\nlow = 1.0\nhigh = 2.0\n'
        '[[param]]\nname = "k1"\n[[param]]\nname = "k2"\nlow = 0.0\n'
    )
    with pytest.raises(ScenarioError) as info:
        tune.load(spec, {"budget": 2})
    assert info.value.problems == [
        "budgit: unknown key (allowed: base, budget, case, finer, held_out, max_base_rms, max_guard_fraction, "
        "max_reference_steps, max_spread, min_adaptation, param, reference, road_set, seed)",
        "param[0].log = 'no': must be true or false",
        "param[2].name = 'k1': 'k1' is tuned twice (each parameter once)",
        "param[3]: k2: bounds [0.0, 300.0] (log) are empty (need low < high, and low > 0 on a log scale)",
        "seed = -1: must be an integer in [0, 4294967295]",
        "reference = 1: must be true or false",
        "--budget = 2: must be an integer in [4, 1000000]",
        info.value.problems[7],  # the parameters of controller, listed
        "finer = 7: the finer run's step 0.001/7 s does not suit short.toml: master.step = 0.00014285714285714287: "
        "must be a whole number of nanoseconds (at least 1e-9 s)",
    ]
    assert info.value.problems[7].startswith(
        "param[1]: 'nosuch' is not a parameter of controller (parameters: "
    )


def test_every_problem_of_one_param_table_is_listed_not_only_its_first(tmp_path):
    """A ``[[param]]`` with several problems once reported the first: its name, then (one fix later) its
    bounds."""
    base = _short(tmp_path)
    spec = tmp_path / "t.toml"
    spec.write_text(f'base = "{base.name}"\n[[param]]\nlow = "abc"\nhigh = nan\nlog = 1\nlwo = 2.0\n' + _K1 + _K1
                    + 'low = "x"\n')  # fmt: skip
    with pytest.raises(ScenarioError) as info:
        tune.load(spec)
    assert info.value.problems == [
        "param[0].lwo: unknown key (allowed: high, log, low, name, start)",
        "param[0].low = 'abc': must be a finite number",
        "param[0].high = nan: must be a finite number",
        "param[0].log = 1: must be true or false",
        "param[0].name = None: must be a parameter name (a non-empty string)",
        "param[2].low = 'x': must be a finite number",
        "param[2].name = 'k1': 'k1' is tuned twice (each parameter once)",
    ]


def test_a_base_with_problems_is_listed_with_the_tuning_file_s_own(tmp_path):
    base = _short(tmp_path)
    base.write_text(base.read_text().replace("step = 1e-3", "step = 0.0"))
    spec = tmp_path / "t.toml"
    spec.write_text(f'base = "{base.name}"\nfiner = 0\n' + _K1)
    with pytest.raises(ScenarioError) as info:
        tune.load(spec)
    assert info.value.problems == [
        "finer = 0: must be an integer in [2, 1000]",
        "base short.toml: master.step = 0.0: must be > 0",
    ]


@pytest.mark.parametrize(
    "args, said",
    [
        (["--params", "k1,nosuch"], "--params nosuch: 'nosuch': no default bounds; give low and high"),
        (["--params", "k1,variant"], "; a tuning file gives others their bounds"),
        (
            ["--params", "k1", "--min-adaptation", "-1"],
            "--min-adaptation = -1.0: must be a finite number >= 0",
        ),
        (
            ["--params", "k1", "--min-adaptation", "nan"],
            "--min-adaptation = nan: must be a finite number >= 0",
        ),
        (["--params", "k1", "--budget", "2000000"], "--budget = 2000000: must be an integer in [4, 1000000]"),
        (["--params", "k1", "--budget", "2", "--seed", "-3"], "2 problem(s)"),
    ],
)
def test_bad_options_are_refused_as_a_file_s_keys_are(tmp_path, capsys, args, said):
    out = tmp_path / "out"
    assert main(["tune", str(_short(tmp_path)), "--out", str(out), *args]) == 2
    err = capsys.readouterr().err
    assert said in err and "Traceback" not in err, err
    assert not out.exists()


def test_the_options_override_a_tuning_file_s_settings_and_obey_its_rules(tmp_path, capsys):
    base = _short(tmp_path)
    spec = tmp_path / "t.toml"
    spec.write_text(f'base = "{base.name}"\nbudget = 40\nseed = 5\n' + _K1)
    t = tune.load(spec, {"budget": 8, "seed": 7, "min_adaptation": 0.0})
    assert (t.budget, t.seed, t.min_adaptation) == (8, 7, 0.0)
    out = tmp_path / "out"
    assert main(["tune", str(spec), "--seed", str(2**32), "--out", str(out)]) == 2
    assert "--seed = 4294967296: must be an integer in [0, 4294967295]" in capsys.readouterr().err
    assert not out.exists()


def test_check_says_a_good_tuning_file_is_ok(tmp_path, capsys):
    base = _short(tmp_path)
    spec = tmp_path / "t.toml"
    spec.write_text(f'base = "{base.name}"\nbudget = 40\n' + _K1)
    assert main(["check", str(spec)]) == 0
    assert "ok (tuning of k1 on short.toml, about 40 evaluations)" in capsys.readouterr().out


def test_a_tuning_whose_every_evaluation_fails_raises_and_writes_no_scenario(tmp_path, monkeypatch):
    """With ``finer = 0`` (now refused) every evaluation failed, and tune exited 0 with a tuned.toml of score
    1000: a tuning that learnt nothing has no result to ship."""
    from pneucosim.orchestrator.studies import tune_search

    def failing(p, todo, fn, **kw):
        return [
            {"case": c["case"], **c["values"], "status": "failed", "error": "boom", "score": None}
            for c in todo
        ]

    monkeypatch.setattr(tune_search, "run_tasks", failing)
    t = tune.from_command_line(str(_short(tmp_path)), "k1", 8, 1)
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "tuned.toml").write_text("stale")
    with pytest.raises(
        tune_search.TuningFailed, match=r"every one of the \d+ evaluations failed.*first error: boom"
    ):
        tune_search.run(t, tmp_path / "out", quiet=True)
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["evaluations.jsonl"]


@pytest.mark.integration
def test_a_tuning_whose_every_evaluation_fails_exits_1_and_says_why(tmp_path, capsys):
    base = _short(tmp_path, 0.01)
    spec = tmp_path / "t.toml"  # a1*a2 = 200 in the base: the controller refuses every a3 above it
    spec.write_text(
        f'base = "{base.name}"\nbudget = 4\n[[param]]\nname = "a3"\nlow = 1000.0\nhigh = 3000.0\n'
    )
    out = tmp_path / "out"
    assert main(["tune", str(spec), "--workers", "1", "--out", str(out), "--quiet"]) == 1
    assert "pneucosim: the tuning failed: every one of the" in capsys.readouterr().err
    assert not (out / "tuned.toml").exists()
    run = json.loads((out / "metadata.json").read_text())["run"]
    assert run["status"] == "failed" and "needs a1*a2 > a3" in run["error"]


# ---- property: any tuning file is accepted with its values in range, or refused with its problems ------
def _toml(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return (
            "nan" if v != v else ("inf" if v == float("inf") else "-inf" if v == float("-inf") else repr(v))
        )
    if isinstance(v, (int, str)):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    return "{" + ", ".join(f"{json.dumps(k)} = {_toml(x)}" for k, x in v.items()) + "}"


_KEYS = sorted(tune.TOP_KEYS - {"base", "param"}) + ["budgit", "system"]
_NAMES = ["k1", "omegaG", "a3", "variant", "x5_source", "nosuch", "", "lambda_0", "m_s0", "lambda_inf_ratio"]


def _scalars():
    from hypothesis import strategies as st

    return st.one_of(
        st.integers(-5, 10**6),
        st.sampled_from([0, 1, 2, 4, 1000, 2**32, 2**32 - 1, 10**10]),
        st.floats(allow_nan=True, allow_infinity=True),
        st.sampled_from([0.0, 0.5, 1.0, 1e-3, 300.0, -1.0]),
        st.booleans(),
        st.text(max_size=4),
    )


def _tuning_files():
    """Random files (any key, any type, any value) and near-valid ones (the keys' own values, some out of
    range): both must be answered, never with another exception."""
    from hypothesis import strategies as st

    value = st.one_of(_scalars(), st.lists(_scalars(), max_size=2))
    param = st.dictionaries(
        st.sampled_from(["name", "low", "high", "log", "lwo"]),
        st.one_of(value, st.sampled_from(_NAMES)),
        max_size=5,
    )
    random = st.fixed_dictionaries(
        {
            "settings": st.dictionaries(st.sampled_from(_KEYS), value, max_size=4),
            "param": st.one_of(st.lists(param, max_size=3), value),
            "base": st.sampled_from(["short.toml", "nosuch.toml", 5, None]),
        }  # fmt: skip
    )
    good = {
        "budget": st.sampled_from([4, 8, 200, 3, 10**6, 10**6 + 1]),
        "seed": st.sampled_from([0, 1, 2**32 - 1, 2**32, -1]),
        "finer": st.sampled_from([2, 4, 5, 8, 1, 3, 1000]),
        "reference": st.booleans(),
        "max_spread": st.floats(-0.1, 1.0),
        "max_guard_fraction": st.floats(-0.1, 1.1),
        "min_adaptation": st.floats(-0.1, 1.0),
        "max_reference_steps": st.sampled_from([1000, 250_000, 999, 10**9, 10**9 + 1]),
        "max_base_rms": st.floats(-0.1, 1.0),
    }
    near_param = st.fixed_dictionaries(
        {"name": st.sampled_from(["k1", "omegaG", "a3", "lambda_0", "m_s0", "variant", "a3_ratio"])},
        optional={"low": st.floats(-1.0, 10.0), "high": st.floats(0.0, 1000.0), "log": st.booleans()},
    )
    near = st.fixed_dictionaries(
        {
            "settings": st.fixed_dictionaries({}, optional=good),
            "param": st.lists(near_param, min_size=1, max_size=3),
            "base": st.just("short.toml"),
        }  # fmt: skip
    )
    return st.one_of(random, near)


def _write(path: Path, f: dict) -> None:
    lines = [] if f["base"] is None else [f"base = {_toml(f['base'])}"]
    lines += [f"{k} = {_toml(v)}" for k, v in f["settings"].items()]
    if isinstance(f["param"], list) and all(isinstance(p, dict) for p in f["param"]):
        for p in f["param"]:
            lines += ["[[param]]"] + [f"{k} = {_toml(v)}" for k, v in p.items()]
    else:
        lines.insert(0, f"param = {_toml(f['param'])}")
    path.write_text("\n".join(lines) + "\n")


def test_any_tuning_file_is_accepted_in_range_or_refused_with_its_problems(tmp_path):
    from hypothesis import given, settings

    base = _short(tmp_path)
    known = {"k1", "omegaG", "a3", "lambda_0", "m_s0"}  # Real parameters of the controller
    known |= {"a3_ratio", "lambda_inf_ratio"}  # and the ratios that set two of them
    spec = tmp_path / "t.toml"
    seen = {"accepted": 0, "refused": 0}

    @settings(max_examples=200, deadline=None)
    @given(_tuning_files())
    def check(f):
        _write(spec, f)
        try:
            t = tune.load(spec)
        except ScenarioError as exc:
            assert exc.problems and all(isinstance(p, str) and p for p in exc.problems)
            seen["refused"] += 1
            return
        seen["accepted"] += 1
        assert t.base == base.resolve()
        assert isinstance(t.budget, int) and 4 <= t.budget <= 10**6 and 0 <= t.seed < 2**32
        assert isinstance(t.finer, int) and 2 <= t.finer <= 1000 and isinstance(t.reference, bool)
        assert 1000 <= t.max_reference_steps <= 10**9 and 0 <= t.max_guard_fraction <= 1
        for v in (t.max_spread, t.min_adaptation):
            assert not isinstance(v, bool) and math.isfinite(v) and v >= 0
        bar = t.max_base_rms
        assert bar is None or (not isinstance(bar, bool) and math.isfinite(bar) and bar > 0)
        names = [p.name for p in t.params]
        assert names and len(set(names)) == len(names) and set(names) <= known
        for p in t.params:
            assert (
                isinstance(p.log, bool) and math.isfinite(p.low) and math.isfinite(p.high) and p.low < p.high
            )
            assert p.low > 0 or not p.log

    check()
    assert seen["accepted"] >= 5 and seen["refused"] >= 100, seen


def test_a_tuned_scenario_of_a_tuned_base_says_tuned_once(tmp_path):
    """``tuned.toml`` of a base that is itself a tuning's result (the road-set tunings start from one)."""
    from pneucosim.orchestrator.engine import toml_file
    from pneucosim.orchestrator.studies import tune_output

    base = ROOT / "scenarios" / "paper-sine-tuned.toml"
    once = tune_output.write_scenario(tune.Tuning(base, ()), {"k1": 2.0}, tmp_path / "once.toml", score=1.0)
    twice = tune_output.write_scenario(tune.Tuning(once, ()), {"k1": 3.0}, tmp_path / "twice.toml", score=1.0)
    for path in (once, twice):
        data = toml_file.read(path, "scenario file")
        assert data["description"].count("tuned by pneucosim tune") == 1, data["description"]
        assert data["parameters"]["controller"]["k1"] == (2.0 if path == once else 3.0)
