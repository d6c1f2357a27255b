"""Ratio parameters, which hold the controller's own conditions by construction (``lambda_inf < lambda_0``,
``a1*a2 > a3``), and the bar on the base's worst RMS: both opt-in, so every other tuning scores as before."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st
from pneucosim.controller import ControllerGains
from pneucosim.orchestrator.cli import main
from pneucosim.orchestrator.engine.errors import ScenarioError
from pneucosim.orchestrator.studies import tune, tune_score
from pneucosim.orchestrator.studies.tune_design import RATIOS, fmu_values, ratio_values

ROOT = Path(__file__).resolve().parents[2]
TUNED = ROOT / "scenarios" / "paper-sine-tuned.toml"


def test_a_ratio_sets_its_parameter_from_the_candidate_s_factors_else_the_scenario_s_else_the_defaults():
    got = fmu_values({"lambda_inf_ratio": 0.25, "lambda_0": 0.4, "a3_ratio": 0.5, "a1": 3.0}, {"a2": 10.0})
    assert got == {"lambda_0": 0.4, "lambda_inf": 0.1, "a1": 3.0, "a3": 15.0}
    default = ControllerGains()
    assert fmu_values({"a3_ratio": 0.5}, {}) == {"a3": 0.5 * default.a1 * default.a2}
    assert fmu_values({"k1": 2.0}, {}) == {"k1": 2.0}  # nothing else is touched


def test_the_ratios_of_a_scenario_give_back_its_parameters():
    values = {"lambda_0": "0.3", "lambda_inf": "0.06", "a1": 4.0, "a2": 5.0, "a3": 2.0}  # as text too
    ratios = ratio_values(values)
    assert ratios == {"lambda_inf_ratio": pytest.approx(0.2), "a3_ratio": pytest.approx(0.1)}
    assert fmu_values(ratios, {k: float(v) for k, v in values.items()}) == pytest.approx(
        {"lambda_inf": 0.06, "a3": 2.0}
    )


def _box(name):
    low, high, log = tune.BOUNDS[name]
    return st.floats(low, high, allow_nan=False)


@given(
    lambda_0=_box("lambda_0"), ratio=_box("lambda_inf_ratio"), a1=_box("a1"), a2=_box("a2"),
    a3_ratio=_box("a3_ratio"),
)  # fmt: skip
def test_every_candidate_of_the_ratio_box_is_a_controller_the_controller_accepts(
    lambda_0, ratio, a1, a2, a3_ratio
):
    """The search box of ``lambda_0, lambda_inf_ratio, a1, a2, a3_ratio`` is a set of valid controllers: no
    candidate is refused by ``ControllerGains``'s checks (as 54 of 192 of the first road-set search were)."""
    values = {"lambda_0": lambda_0, "lambda_inf_ratio": ratio, "a1": a1, "a2": a2, "a3_ratio": a3_ratio}
    ControllerGains(**fmu_values(values, {}))  # raises ParameterError on a broken condition


def test_a_ratio_and_the_parameter_it_sets_are_not_tuned_together(tmp_path, capsys):
    t = tune.from_command_line(str(TUNED), "lambda_0,lambda_inf_ratio,a1,a2,a3_ratio", 8, 1)
    assert [p.name for p in t.params][-1] == "a3_ratio" and set(RATIOS) <= {p.name for p in t.params}
    assert (
        main(["tune", str(TUNED), "--params", "lambda_inf,lambda_inf_ratio", "--out", str(tmp_path / "o")])
        == 2
    )
    err = capsys.readouterr().err
    assert "'lambda_inf_ratio' sets 'lambda_inf', which is tuned too" in err, err
    assert not (tmp_path / "o").exists()


def _run(rms: float):
    return {"rms_acceleration": rms, "max_rtf": 0.3, "max_abs_rsd_settled": 0.5, "guard_fraction": 0.0,
            "adaptation": 0.5, "ppf_violations": 0, "complete": True}  # fmt: skip


def _spec(tmp_path, extra: str) -> Path:
    spec = tmp_path / "t.toml"
    spec.write_text(f'base = "{TUNED}"\n{extra}[[param]]\nname = "k1"\n')
    return spec


def test_a_bar_on_the_base_adds_ten_times_its_relative_excess_and_no_bar_adds_no_key(tmp_path):
    spread = (("a", 0.176), ("b", 0.18), ("c", 0.178))  # 2.3 %: no penalty of its own
    runs = {label: _run(rms) for label, rms in spread}
    barred = tune.load(_spec(tmp_path, "max_base_rms = 0.16\n"))
    score, pen = tune_score.score(barred, runs)
    assert pen["base_bar"] == pytest.approx(0.125)  # the worst, 0.18, is 12.5 % above 0.16
    assert score == pytest.approx(0.18 + 10 * 0.125)
    assert tune_score.score(tune.load(_spec(tmp_path, "max_base_rms = 0.2\n")), runs)[1]["base_bar"] == 0.0
    unbarred = tune.load(_spec(tmp_path, ""))
    # the logs of tunings without a bar unchanged
    assert "base_bar" not in tune_score.score(unbarred, runs)[1]


@pytest.mark.parametrize("value", ["0.0", "-0.1", '"high"'])
def test_a_bar_that_is_not_a_positive_number_is_refused(tmp_path, value):
    with pytest.raises(ScenarioError) as exc:
        tune.load(_spec(tmp_path, f"max_base_rms = {value}\n"))
    assert any(p.startswith("max_base_rms = ") and "> 0" in p for p in exc.value.problems), exc.value


def test_a_ratio_s_bounds_stay_below_one(tmp_path):
    spec = tmp_path / "t.toml"
    spec.write_text(f'base = "{TUNED}"\n[[param]]\nname = "a3_ratio"\nlow = 0.5\nhigh = 1.0\n')
    with pytest.raises(ScenarioError) as exc:
        tune.load(spec)
    assert exc.value.problems == ["param[0]: a3_ratio: high = 1.0: a ratio must stay below 1"]
