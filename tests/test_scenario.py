"""Scenarios are validated by the object the code uses: the file's allowed keys come from ``Scenario``'s
fields, and constructing one (``with_changes`` included) checks it as a whole."""

from __future__ import annotations

import re
from dataclasses import fields
from pathlib import Path

import pytest
from pneucosim.orchestrator.engine import scenario
from pneucosim.orchestrator.engine.errors import ScenarioError

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "scenarios" / "paper-sine.toml"


def test_every_field_but_the_path_is_a_key_of_the_file_and_nothing_else_is():
    keys = scenario._allowed_keys()
    named = {f.name: f.metadata.get("toml") for f in fields(scenario.Scenario)}
    assert [n for n, toml in named.items() if toml is None] == ["path"]
    for toml in filter(None, named.values()):
        section, _, key = toml.rpartition(".")
        assert key in keys[section]
    assert sum(len(v) for k, v in keys.items() if k) == len([t for t in named.values() if t and "." in t])
    assert {"exchange", "time"} <= keys["master"]  # once two hand-kept lists, and "exchange" was refused


@pytest.mark.parametrize(
    "changes, said",
    [
        ({"step": -1.0}, "master.step = -1.0: must be > 0"),
        ({"step": 3e-3}, "master.step = 0.003: must divide stop_time - start_time"),
        ({"stop_time": float("nan")}, "experiment.stop_time = nan: must be a finite number"),
        ({"algorithm": "rk4"}, "master.algorithm = 'rk4': must be one of"),
        ({"time_grid": "float"}, "master.time = 'float': must be one of"),
        ({"output_interval": 1.5e-3}, "output.interval = 0.0015: must be a whole multiple"),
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


def test_a_file_reports_its_key_problems_and_its_whole_scenario_problems_together(tmp_path):
    path = tmp_path / "s.toml"
    text = PAPER.read_text().replace(
        'system = "paper-loop.ssd"', f'system = "{ROOT / "scenarios" / "paper-loop.ssd"}"'
    )
    # connection-order exchange needs zero-order hold: the shipped linear extrapolation goes
    text = "\n".join(line for line in text.splitlines() if not line.startswith("extrapolation ="))
    path.write_text(
        text.replace(
            "step = 1e-3", 'step = 3e-3\nbogus = 1\nexchange = "connection-order"\ntime = "products"'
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
