"""``pneucosim tune`` over a road set: the cases are checked like scenario files, every problem named by its
case; the score is the mean ratio to the passive car plus penalties for being worse than passive and for
limit events the passive car does not reach; the held-out cases are judged once, with the best, and resume
replays the baseline with the rest."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from pneucosim.orchestrator.cli import main
from pneucosim.orchestrator.engine.errors import ScenarioError
from pneucosim.orchestrator.studies import tune, tune_score

from .test_tune import _short

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "scenarios" / "paper-sine.toml"
TUNINGS = ROOT / "scenarios" / "tunings"


def _run(rms, samples=100, guard=0.0, **counts):
    return {"rms_acceleration": rms, "max_rtf": 0.5, "max_abs_rsd_settled": 0.5, "guard_fraction": guard,
            "adaptation": 0.5, "ppf_violations": 0, "complete": True, "samples": samples,
            **{k: counts.get(k, 0) for k in tune_score.LIMIT_KEYS}}  # fmt: skip


def test_the_road_score_is_the_mean_ratio_to_passive_plus_penalties():
    cases = (tune.tune_cases.Case("a"), tune.tune_cases.Case("b"))
    t = tune.Tuning(PAPER, (), cases=cases)
    runs = {"cosim": _run(0.2), "reference": _run(0.199)}  # the base: its worst, 0.2, against passive 1.0
    baseline = {"base": {"": _run(1.0, rebound_stop_samples=5)}, "case": {"a": _run(2.0), "b": _run(0.5)}}
    s, pen = tune_score.score(t, runs, {"a": _run(1.0), "b": _run(0.25)}, baseline)
    assert s == pytest.approx((0.2 + 0.5 + 0.5) / 3) and pen["passive"] == pen["limits"] == 0.0
    # worse than passive on b: ten times the excess of the ratio
    s, pen = tune_score.score(t, runs, {"a": _run(1.0), "b": _run(0.6)}, baseline)
    assert pen["passive"] == pytest.approx(0.2) and s == pytest.approx((0.2 + 0.5 + 1.2) / 3 + 2.0)
    # a limit event on a road where the passive car has none of its kind: 0.1 plus its fraction of samples
    s, pen = tune_score.score(t, runs, {"a": _run(1.0, lift_off_samples=30), "b": _run(0.25)}, baseline)
    assert pen["limits"] == pytest.approx(0.1 + 0.3)
    # ... but one the passive car reaches too is the road's doing (the base's rebound stop)
    both = {k: {**r, "rebound_stop_samples": 7} for k, r in runs.items()}
    assert tune_score.score(t, both, {"a": _run(1.0), "b": _run(0.25)}, baseline)[1]["limits"] == 0.0
    s, pen = tune_score.score(t, runs, {"a": _run(1.0, guard=0.15), "b": _run(0.25)}, baseline)
    assert pen["case_guard"] == pytest.approx(0.1)
    failed = {"a": {**_run(1.0), "complete": False}, "b": _run(0.25)}
    assert tune_score.score(t, runs, failed, baseline)[0] == tune_score.FAILED


def _spec(tmp_path: Path, body: str, top: str = "") -> Path:
    base = _short(tmp_path)
    spec = tmp_path / "t.toml"
    spec.write_text(f'base = "{base.name}"\nbudget = 8\n{top}[[param]]\nname = "k1"\n{body}')
    return spec


def test_every_problem_of_the_cases_is_listed_and_named_by_its_case(tmp_path):
    body = """
[[case]]
name = "a"
stop_time = -1.0
colour = "red"
[[case]]
name = "a"
run = "fmusim"
[[case]]
name = "typo"
parameters.road = { frequncy = 2.0 }
[[held_out]]
name = "bad value"
parameters.road = { frequency = -2.0 }
[[held_out]]
parameters = 5
"""
    with pytest.raises(ScenarioError) as exc:
        tune.load(_spec(tmp_path, body))
    text = "\n".join(exc.value.problems)
    for said in (
        "case[0].stop_time = -1.0: must be a finite number > 0 [s]",
        "case[0].colour: unknown key (allowed: limits, name, parameters, run, step, stop_time)",
        "case[1].name = 'a': two cases of one name",
        "case[1].run = 'fmusim': must be one of 'reference', 'cosimulation'",
        "case[2] (typo): ",
        "frequncy",
        "held_out[0] (bad value): ",
        "held_out[1].name = None: must name the case",
        "held_out[1].parameters = 5: must be [case.parameters.COMPONENT] tables",
    ):
        assert said in text, (said, text)


def test_a_road_set_file_is_read_before_the_tuning_file_s_own_cases(tmp_path):
    spec = _spec(tmp_path, "", 'road_set = "nosuch.toml"\n')
    with pytest.raises(ScenarioError, match="road_set = 'nosuch.toml': must name a file"):
        tune.load(spec)
    (tmp_path / "roads.toml").write_text('x = 1\n[[case]]\nname = "2 Hz"\ncolour = 1\n')
    with pytest.raises(ScenarioError) as exc:
        tune.load(_spec(tmp_path, "", 'road_set = "roads.toml"\n'))
    assert [p.split(" (allowed")[0] for p in exc.value.problems] == [
        "road_set roads.toml: x: unknown key",
        "road_set roads.toml: case[0].colour: unknown key",
    ]
    (tmp_path / "roads.toml").write_text('[[case]]\nname = "2 Hz"\nparameters.road = { frequency = 2.0 }\n')
    t = tune.load(_spec(tmp_path, '[[case]]\nname = "long"\nstop_time = 0.5\n', 'road_set = "roads.toml"\n'))
    assert [c.name for c in t.cases] == ["2 Hz", "long"] and t.held_out == ()
    base = t.cases[0].scenario(tune.cosim.load(t.base, build=False))
    assert base.parameters["road"]["frequency"] == 2.0 and base.parameters["road"]["amplitude"] == 0.02


def test_a_start_outside_its_bounds_is_refused(tmp_path):
    with pytest.raises(ScenarioError) as exc:
        tune.load(_spec(tmp_path, "start = 500.0\n"))
    assert exc.value.problems == ["param[0].start = 500.0: must lie within the bounds [1.0, 300.0]"]


def test_the_shipped_road_set_tunings_check(capsys):
    for name in (
        "roads-proposed.toml",
        "roads-lqr.toml",
        "roads-proposed-barred.toml",
        "roads-lqr-barred.toml",
    ):
        assert main(["check", str(TUNINGS / name)]) == 0
        assert "and 8 road cases (5 held out), about 1152 evaluations" in capsys.readouterr().out


@pytest.mark.integration
def test_a_road_set_tuning_judges_the_held_out_cases_once_and_resumes_by_replay(tmp_path, capsys):
    body = """
[[param]]
name = "k2"
start = 10.0
[[case]]
name = "2 Hz"
parameters.road = { frequency = 2.0 }
[[case]]
name = "bump"
run = "cosimulation"
stop_time = 0.3
parameters.road = { kind = "bump", bump_start = 0.1, speed = 5.555555555555555 }
parameters.plant = { dm_s = 0.0, z_s_init = 0.0, pressure_init = "equilibrium" }
[[held_out]]
name = "3 Hz"
parameters.road = { frequency = 3.0 }
"""
    spec = _spec(tmp_path, body, "min_adaptation = 0.0\n")
    out = tmp_path / "out"
    assert main(["tune", str(spec), "--workers", "1", "--out", str(out)]) == 0
    said = capsys.readouterr().out
    assert "road set: RMS acc. tuned / passive" in said and "held out (never seen by the search)" in said
    rows = [json.loads(line) for line in (out / "evaluations.jsonl").read_text().splitlines()]
    kinds = [r.get("kind", "candidate") for r in rows]
    assert kinds.count("baseline") == 4 and kinds.count("held_out") == 1  # base, 2 cases, 1 held out
    search = [r for r in rows if "kind" not in r]
    assert all(set(r["cases"]) == {"2 Hz", "bump"} for r in search if r["status"] == "ok")
    assert search[0]["k2"] == pytest.approx(10.0)  # the search starts at the given start
    summary = json.loads((out / "tuning.json").read_text())
    held = summary["road_set"]["held_out"]["3 Hz"]
    assert held["ratio"] == held["tuned"]["rms_acceleration"] / held["passive"]["rms_acceleration"]
    assert set(summary["road_set"]["case"]) == {"2 Hz", "bump"}
    assert (
        "road cases of the RMS body acceleration over the passive car's" in (out / "tuned.toml").read_text()
    )
    # again into the same folder: the baseline, the search and the held-out cases are all read back
    assert main(["tune", str(spec), "--workers", "1", "--out", str(out)]) == 0
    assert (out / "evaluations.jsonl").read_text().count("\n") == len(rows)
    assert json.loads((out / "tuning.json").read_text())["road_set"] == summary["road_set"]


@pytest.mark.integration
def test_a_road_set_tuning_checks_on_a_checkout_whose_fmus_are_not_built(tmp_path, monkeypatch, capsys):
    # a fresh checkout: the system's FMU folder is empty until something builds it; the cases are checked
    # against the base's FMUs, so these are built first (before, every case read "no such FMU file")
    from pneucosim.fmus.wrappers import builder

    scenarios, build = tmp_path / "scenarios", tmp_path / "fmus" / "build"
    scenarios.mkdir()
    build.mkdir(parents=True)
    (scenarios / "paper-loop.ssd").write_text((ROOT / "scenarios" / "paper-loop.ssd").read_text())
    _short(scenarios).write_text(_short(tmp_path).read_text().replace(str(ROOT / "scenarios") + "/", ""))
    spec = scenarios / "t.toml"
    spec.write_text(
        'base = "short.toml"\nbudget = 8\n[[param]]\nname = "k1"\n'
        '[[case]]\nname = "2 Hz"\nparameters.road = { frequency = 2.0 }\n'
    )
    monkeypatch.setattr(builder, "DEFAULT_OUT", build)
    assert main(["check", str(spec)]) == 0, capsys.readouterr()
    assert "and 1 road case (0 held out)" in capsys.readouterr().out
    assert sorted(p.name for p in build.glob("*.fmu")) == sorted(f"{s.model}.fmu" for s in builder.FMUS)
