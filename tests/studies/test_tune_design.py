"""The LQR's design weights as tuning parameters: a candidate's weights become the FMU's gains by the
Riccati design, only an LQR base takes them, and a controller without adaptation is not asked to adapt."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest
from pneucosim.controller import ControllerGains, lqr
from pneucosim.orchestrator.cli import main
from pneucosim.orchestrator.studies import tune, tune_score
from pneucosim.orchestrator.studies.tune_design import fmu_values, is_design_weight

ROOT = Path(__file__).resolve().parents[2]
LQR = ROOT / "scenarios" / "paper-sine-lqr.toml"


def test_weights_become_the_gains_of_their_design_and_the_rest_passes_through():
    values = {"lqr_z_ref": 0.02, "lqr_zdot_ref": 0.05, "k1": 3.0}
    got = fmu_values(values, {"variant": "lqr", "m_s0": 600.0})
    want = lqr.design(ControllerGains(variant="lqr", m_s0=600.0), {"z_ref": 0.02, "zdot_ref": 0.05})
    assert [got[f"lqr_k{i}"] for i in range(1, 7)] == list(want)
    assert got["k1"] == 3.0 and not any(is_design_weight(k) for k in got)
    # the nominal model matters: another valve, other gains
    assert fmu_values(values, {"variant": "lqr"})["lqr_k5"] != got["lqr_k5"]


def test_the_default_weights_give_the_default_gains():
    # to the Riccati solver's last digits (LAPACK's, which vary by CPU): tests/models/test_lqr.py's tolerance
    shipped = tuple(getattr(ControllerGains(), f"lqr_k{i}") for i in range(1, 7))
    assert lqr.design() == pytest.approx(shipped, rel=1e-9)
    assert lqr.WEIGHTS["zdot_ref"] == lqr.WEIGHTS["zu_ref"] == math.inf  # left out of the default cost


def test_weights_of_the_lqr_are_refused_on_a_base_whose_controller_is_not_the_lqr(tmp_path, capsys):
    text = LQR.read_text().replace(
        'system = "paper-loop.ssd"', f'system = "{ROOT / "scenarios" / "paper-loop.ssd"}"'
    )
    base = tmp_path / "base.toml"
    base.write_text(re.sub(r'variant = "lqr"', 'variant = "proposed"', text))
    assert main(["tune", str(base), "--params", "lqr_z_ref", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "'lqr_z_ref' is a weight of the LQR's design" in err and "(it is 'proposed')" in err, err
    assert not (tmp_path / "o").exists()
    assert tune.from_command_line(str(LQR), "lqr_z_ref,lqr_v_ref", 8, 1).params[0].name == "lqr_z_ref"


def _run(rms: float, adaptation):
    return {"rms_acceleration": rms, "max_rtf": 0.3, "max_abs_rsd_settled": 0.5, "guard_fraction": 0.0,
            "adaptation": adaptation, "ppf_violations": 0, "complete": True}  # fmt: skip


@pytest.mark.parametrize("adaptation, penalty", [(None, 0.0), (0.0, 0.15), (0.5, 0.0)])
def test_only_a_controller_that_adapts_is_asked_to_adapt(adaptation, penalty):
    t = tune.from_command_line(str(LQR), "lqr_z_ref", 8, 1)
    runs = {label: _run(0.2, adaptation) for label in ("a", "b", "c")}
    score, pen = tune_score.score(t, runs)
    assert pen["adaptation"] == pytest.approx(penalty) and score == pytest.approx(0.2 + 10 * penalty)
