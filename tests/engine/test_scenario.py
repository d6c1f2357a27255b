"""Scenarios are validated by the object the code uses: the file's allowed keys come from ``Scenario``'s
fields, and constructing one (``with_changes`` included) checks it as a whole."""

from __future__ import annotations

import json
import re
from dataclasses import fields
from pathlib import Path

import pytest
from pneucosim.orchestrator.engine import scenario
from pneucosim.orchestrator.engine.errors import ScenarioError

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "scenarios" / "paper-sine.toml"


def test_every_field_but_the_path_is_a_key_of_the_file_and_nothing_else_is():
    keys = scenario._allowed_keys()
    named = {f.name: f.metadata.get("toml") for f in fields(scenario.Scenario)}
    assert [n for n, toml in named.items() if toml is None] == ["path", "studies"]  # studies: the rest
    for toml in filter(None, named.values()):
        section, _, key = toml.rpartition(".")
        assert key in keys[section]
    assert sum(len(v) for k, v in keys.items() if k) == len([t for t in named.values() if t and "." in t])
    assert {"exchange", "time"} <= keys["master"]  # once two hand-kept lists, and "exchange" was refused


@pytest.mark.parametrize(
    "field, value",
    [("step", -1.0), ("step", "abc"), ("stop_time", float("nan")), ("algorithm", "rk4"), ("time_grid", 1)],
)
def test_a_field_s_rule_is_declared_once_and_the_file_and_the_object_say_the_same(tmp_path, field, value):
    """The file reader and ``Scenario``'s own checks both take a value through the rule its field declares
    (``toml_file.key(..., rule=...)``): once two tables of rules, and two wordings of one problem."""
    from pneucosim.orchestrator.engine.toml_file import rules

    f = scenario.Scenario.__dataclass_fields__[field]
    toml, rule = f.metadata["toml"], f.metadata["rule"]
    assert rules(scenario.Scenario)[toml] is rule
    said = rule.problem(toml, value)
    with pytest.raises(ScenarioError) as built:
        scenario.load(PAPER).with_changes(**{field: value})
    assert said in built.value.problems
    section, _, key = toml.rpartition(".")
    path = _scenario(tmp_path, f"[{section}]\n{key} = {json.dumps(value) if value == value else 'nan'}\n")
    with pytest.raises(ScenarioError) as read:
        scenario.load(path)
    assert read.value.problems == [said]


def test_every_file_is_read_by_one_reader_that_names_the_file(tmp_path):
    from pneucosim.orchestrator.engine import toml_file
    from pneucosim.orchestrator.studies import sweep_file, tune

    bad = tmp_path / "bad.toml"
    bad.write_text("base = = 1\n")
    for load in (scenario.load, sweep_file.load, tune.load):
        with pytest.raises(ScenarioError, match=re.escape(f"{bad}: 1 problem(s)")) as info:
            load(bad)
        assert info.value.problems[0].startswith("not valid TOML: ")
    with pytest.raises(ScenarioError, match="cannot read the sweep file: "):
        sweep_file.load(tmp_path / "nosuch.toml")
    assert toml_file.peek(bad) is None and not sweep_file.is_sweep_file(bad) and not tune.is_tuning_file(bad)
    modules = ROOT.glob("orchestrator/**/*.py")
    assert [p.name for p in modules if "import tomllib" in p.read_text()] == ["toml_file.py"]


@pytest.mark.parametrize(
    "changes, said",
    [
        ({"step": -1.0}, "master.step = -1.0: must be > 0"),
        ({"step": 3e-3}, "master.step = 0.003: must divide stop_time - start_time"),
        ({"stop_time": float("nan")}, "experiment.stop_time = nan: must be a finite number"),
        ({"algorithm": "rk4"}, "master.algorithm = 'rk4': must be one of"),
        ({"time_grid": "float"}, "master.time = 'float': must be one of"),
        ({"output_interval": 1.5e-4}, "output.interval = 0.00015: must be a whole multiple"),
        ({"rates": {"plant": 3}}, "master.rates.plant = 3: must divide the number of steps"),
        (
            {"algorithm": "gauss-seidel", "extrapolation": "linear"},
            "'gauss-seidel': multi-rate and extrapolation",
        ),
        (
            {"exchange": "connection-order", "extrapolation": "linear"},
            "'connection-order': only for single-rate",
        ),
        ({"time_grid": "products", "algorithm": "adaptive"}, "'products': only for a fixed single-rate step"),
        ({"record": ()}, "output.variables = (): must be a non-empty list"),
    ],
)
def test_with_changes_cannot_build_an_invalid_scenario(changes, said):
    sc = scenario.load(PAPER)
    with pytest.raises(ScenarioError) as info:
        sc.with_changes(**changes)
    assert any(said in p for p in info.value.problems), info.value.problems
    assert str(PAPER) in str(info.value)


#: the columns of every shipped scenario's results.csv (none names output.variables)
PAPER_RECORD = (
    "road.z_r",
    "plant.z_s",
    "plant.zdot_s",
    "plant.z_u",
    "plant.zdot_u",
    "plant.P",
    "plant.zddot_s",
    "plant.x5",
    "plant.F_t",
    "plant.RSD",
    "plant.RTF",
    "plant.L",
    "controller.u",
    "controller.e1",
    "controller.ppf_lower",
    "controller.ppf_upper",
    "controller.xhat1",
    "controller.xhat2",
    "controller.xhat5",
    "controller.ghat",
    "controller.theta2_norm",
    "controller.theta3_norm",
    "controller.thetaG_norm",
    "controller.ppf_violations",
    "controller.guard_active",
    "valve.u_applied",
    "valve.mdot",
)


def test_a_scenario_that_names_no_outputs_records_pneucosim_s_columns_and_the_engine_every_output():
    """The default is the domain's: pneucosim's records the columns every run has recorded; the generic
    engine, which knows nothing of these models, every Real output."""
    from pneucosim.orchestrator.studies import cosim

    assert cosim.load(PAPER).record == PAPER_RECORD
    generic = scenario.load(PAPER).record
    assert set(PAPER_RECORD) < set(generic) and "plant.F_air" in generic
    assert generic[:3] == ("road.z_r", "road.zdot_r", "plant.z_s")  # system order, then the model's


def test_a_file_reports_its_key_problems_and_its_whole_scenario_problems_together(tmp_path):
    path = tmp_path / "s.toml"
    text = PAPER.read_text().replace(
        'system = "paper-loop.ssd"', f'system = "{ROOT / "scenarios" / "paper-loop.ssd"}"'
    )
    # connection-order exchange needs zero-order hold: the shipped linear extrapolation goes
    text = "\n".join(line for line in text.splitlines() if not line.startswith("extrapolation ="))
    path.write_text(
        re.sub(
            r"^step = .*$",
            'step = 3e-3\nbogus = 1\nexchange = "connection-order"\ntime = "products"',
            text,
            flags=re.M,
        )
    )
    with pytest.raises(ScenarioError) as info:
        scenario.load(path)
    problems = info.value.problems
    assert any("master.bogus: unknown key" in p for p in problems)
    assert any("master.step = 0.003: must divide" in p for p in problems)
    assert any(
        "output.interval = 0.001: must be a whole multiple of master.step = 0.003" in p for p in problems
    )
    assert len(problems) == 3, problems  # exchange and time are keys of the file, valid together here


@pytest.mark.parametrize(
    "changes, said",
    [
        ({"step": 1e-10}, "master.step = 1e-10: must be a whole number of nanoseconds (at least 1e-9 s)"),
        ({"step": 1.0000000005e-3}, "must be a whole number of nanoseconds"),
        ({"output_interval": 100.0, "stop_time": 0.1}, "output.interval = 100.0: must not exceed stop_time"),
    ],
)
def test_a_step_the_nanosecond_clock_cannot_count_or_an_interval_beyond_the_run_is_refused(changes, said):
    """Once: a step of 1e-10 s ran "complete" with time never advancing, a step of no whole nanoseconds ended
    short of stop_time, and an output interval beyond the run passed."""
    base = scenario.load(ROOT / "scenarios" / "paper-sine.toml")
    with pytest.raises(ScenarioError, match=re.escape(said)):
        base.with_changes(**changes)


# ---- every problem at once: the file's own and its names against the FMUs (#24) ---------------------------
SSD = ROOT / "scenarios" / "paper-loop.ssd"


def _scenario(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "s.toml"
    path.write_text(f'system = "{SSD}"\n{body}')
    return path


def test_check_lists_the_file_s_problems_and_its_names_against_the_fmus_together(tmp_path, capsys):
    """``check`` once listed only the file's own problems (a bad step): the parameters, recorded outputs,
    rates and extrapolated inputs it names wrong came out one fix later."""
    from pneucosim.orchestrator.cli import main

    path = _scenario(
        tmp_path,
        '[master]\nstep = 0\nalgorithm = "nope"\nrates = { nosuch = 2 }\nextrapolate = { "plant.nosuch" = "zoh" }\n'
        '[output]\nvariables = ["plant.nosuch", "plant.z_s"]\n'
        '[regress]\nthresholds = { "plant.nothing" = 1.0 }\n'
        '[parameters.controller]\nnosuch = 1\nk1 = "abc"\n[parameters.nocomp]\nx = 1\n',
    )
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    for said in (
        "master.step = 0: must be > 0",
        "master.algorithm = 'nope': must be one of",
        "parameters.nocomp: no component 'nocomp'",
        "parameters.controller.nosuch: AdaptiveFuzzyController has no parameter 'nosuch'",
        "parameters.controller.k1 = 'abc': must be float",
        "output.variables: 'plant.nosuch' is not a Real output of plant",
        "master.rates.nosuch: no component 'nosuch'",
        "master.extrapolate.plant.nosuch: not a connected input",
        "regress.thresholds.plant.nothing: not a Real output of a component",
    ):
        assert said in err, (said, err)
    assert f"{path}: 9 problem(s)" in err, err


@pytest.mark.parametrize("command", ["run", "reference", "regress", "compare"])
def test_every_command_that_runs_a_scenario_lists_all_its_problems_at_once(tmp_path, capsys, command):
    """``check`` listed them all, but ``run``, ``reference``, ``regress`` and ``compare`` showed the file's
    own first and the names it gets wrong against the FMUs one fix later."""
    from pneucosim.orchestrator.cli import main

    path = _scenario(tmp_path, '[master]\nstep = 0\n[parameters.controller]\nnosuch = 1\n'
                     '[output]\nvariables = ["plant.nosuch"]\n')  # fmt: skip
    out = tmp_path / "out"
    assert main([command, str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{path}: 3 problem(s)" in err and "plant.nosuch" in err and "'nosuch'" in err, err
    assert not out.exists()


def test_a_threshold_on_no_output_is_refused(tmp_path):
    from pneucosim.orchestrator.studies import cosim

    path = _scenario(tmp_path, '[regress]\nthresholds = { "plant.z_s" = 1e-3, "plant.zs" = 1e-3 }\n')
    with pytest.raises(ScenarioError, match=r"regress.thresholds.plant.zs: not a Real output") as info:
        cosim.check_scenario(path)
    assert len(info.value.problems) == 1


def test_the_regress_section_is_the_study_s_and_checked_with_the_scenario(tmp_path):
    """``[regress]`` is read by the study, not the engine: its problems and a section no study reads are
    listed with the scenario's, naming its file."""
    from pneucosim.orchestrator.studies import cosim, regress

    path = _scenario(tmp_path, "[regress]\nsteps = 1\nhorizon = -1.0\nbogus = 2\n[mastr]\nstep = 1e-3\n")
    sc = scenario.load(path)  # the engine reads neither section
    with pytest.raises(ScenarioError) as info:
        cosim.check_scenario(path)
    assert str(path) in str(info.value)
    problems = info.value.problems
    assert "regress.bogus: unknown key (allowed: horizon, steps, thresholds)" in problems
    assert "regress.steps = 1: must be a list of at least two step sizes [s]" in problems
    assert "regress.horizon = -1.0: must be > 0" in problems
    assert any(p.startswith("mastr: unknown key (allowed: ") and "regress" in p for p in problems), problems
    assert len(problems) == 4, problems
    with pytest.raises(ScenarioError, match=re.escape("regress.steps = 1: must be a list")):
        regress.settings(sc)
    shipped = regress.settings(scenario.load(PAPER))
    assert shipped == regress.Settings(steps=(2.5e-4, 1.25e-4, 6.25e-5), horizon=0.5)


@pytest.mark.parametrize("seed", [2**31, 2**33, -(2**31) - 1])
def test_an_integer_parameter_an_fmi_integer_cannot_hold_is_refused_not_wrapped(tmp_path, seed):
    """fmi2Integer is a C int: a road seed of 2**33 was passed on and wrapped silently (#24)."""
    from pneucosim.orchestrator.studies import cosim

    path = _scenario(tmp_path, f'[parameters.road]\nkind = "iso8608"\nseed = {seed}\n')
    with pytest.raises(ScenarioError, match=rf"parameters.road.seed = {seed}: must fit an FMI Integer"):
        cosim.check_scenario(path)
    cosim.check_scenario(_scenario(tmp_path, '[parameters.road]\nkind = "iso8608"\nseed = 2147483647\n'))


@pytest.mark.integration
def test_the_tool_s_own_exported_ssp_runs_as_a_scenario_s_system_with_the_same_results(tmp_path):
    """An exported .ssp named as ``system`` once failed: its components' sources (``resources/X.fmu``) were
    looked for beside the archive, not in it."""
    from pneucosim.orchestrator.cli import main

    ssp = tmp_path / "p.ssp"
    assert main(["export-ssp", str(PAPER), "--out", str(ssp)]) == 0
    text = PAPER.read_text().replace("stop_time = 10.0", "stop_time = 0.05")
    plain, packed = tmp_path / "plain.toml", tmp_path / "packed.toml"
    plain.write_text(text.replace('system = "paper-loop.ssd"', f'system = "{SSD}"'))
    packed.write_text(text.replace('system = "paper-loop.ssd"', f'system = "{ssp}"'))
    assert main(["check", str(packed)]) == 0
    for name in ("plain", "packed"):
        assert main(["run", str(tmp_path / f"{name}.toml"), "--out", str(tmp_path / name), "--quiet"]) == 0
    assert (tmp_path / "plain" / "results.csv").read_bytes() == (
        tmp_path / "packed" / "results.csv"
    ).read_bytes()


# ---- sweep files: a bounded number of cases, listed with safe points (#24) ---------------------------------
def _sweep(tmp_path: Path, mode: str, samples, grid: int = 2) -> Path:
    path = tmp_path / "sw.toml"
    path.write_text(
        f'base = "{PAPER}"\nmode = "{mode}"\nsamples = {samples}\n'
        '[[axis]]\nname = "m"\nparameter = "plant.m_s0"\ndistribution = {kind = "uniform", low = 450.0, high = 650.0}\n'
        f'[[axis]]\nname = "k"\nparameter = "controller.k1"\nrange = {{start = 1.0, stop = 2.0, num = {grid}}}\n'
    )
    return path


@pytest.mark.parametrize(
    "mode, samples, grid, said",
    [
        ("monte-carlo", 10**10, 2, "samples = 10000000000: must be an integer in [1, 100000]"),
        (
            "both",
            60_000,
            2,
            "the sweep makes 120000 cases (grid points x samples): at most 100000 are allowed",
        ),
        ("grid", 1, 10**9, "num = integer in [1, 100000]"),
    ],
)
def test_a_sweep_of_too_many_cases_is_refused_at_once(tmp_path, mode, samples, grid, said):
    from pneucosim.orchestrator.studies import sweep_file

    with pytest.raises(ScenarioError) as info:
        sweep_file.load(_sweep(tmp_path, mode, samples, grid))
    assert any(said in p for p in info.value.problems), info.value.problems
    assert len(sweep_file.load(_sweep(tmp_path, "monte-carlo", 60_000)).cases()) == 60_000  # grid: ignored


def test_one_sigterm_stops_check_of_a_sweep_of_many_samples(tmp_path, monkeypatch):
    """``check`` of a Monte Carlo file with a huge ``samples`` once ignored a single SIGTERM or Ctrl-C: listing
    its cases had no safe point. One signal, arrived while the cases are listed, ends ``check`` with 143.
    (Deterministic: the signal is sent from inside the listing, not after a sleep that a fast machine
    outruns.)"""
    import os
    import signal

    from pneucosim.orchestrator.cli import main
    from pneucosim.orchestrator.studies import sweep_file

    path = _sweep(tmp_path, "monte-carlo", 100_000)
    real, sent = sweep_file.checkpoint, []

    def checkpoint():  # the listing's safe point: the signal arrives while the cases are listed
        if not sent:
            sent.append(True)
            os.kill(os.getpid(), signal.SIGTERM)
        real()

    monkeypatch.setattr(sweep_file, "checkpoint", checkpoint)
    assert main(["check", str(path)]) == 143
    assert sent
    from pneucosim.orchestrator.engine.stop_signals import STOP

    assert not STOP.requested  # the request ended with its command: it stopped every later run once
