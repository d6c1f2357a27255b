"""The monolithic reference, checked against itself, the co-simulation's convergence to it, and the
committed regression baseline."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pneucosim.orchestrator.cli import main
from pneucosim.orchestrator.engine import scenario
from pneucosim.orchestrator.studies import reference, regress, regression_baseline

pytestmark = pytest.mark.integration
ROOT = Path(__file__).resolve().parents[2]
SCEN = {
    "passive": "paper-sine-passive",
    "backstepping": "paper-sine-backstepping",
    "back_cfc": "paper-sine-back-cfc",
    "back_ppf": "paper-sine-back-ppf",
    "proposed": "paper-sine",
}
VARS = ("plant.z_s", "plant.zddot_s", "plant.P", "controller.u")


def _load(variant: str) -> scenario.Scenario:
    return scenario.load(ROOT / "scenarios" / f"{SCEN[variant]}.toml")


@pytest.mark.parametrize("variant", ["backstepping", "proposed"])
def test_reference_two_solvers_agree(variant):
    sc = _load(variant).with_changes(stop_time=2.0, record=VARS)
    a = reference.simulate(sc, tolerances=reference.Tolerances("DOP853", 1e-10)).signals
    b = reference.simulate(sc, tolerances=reference.Tolerances("LSODA", 1e-9, 10.0)).signals
    # stated bound: both solutions agree within 1e-7 m, 1e-3 m/s^2, 10 Pa and 0.1 V over 2 s; the
    # co-simulation errors tested below are 3 to 4 orders of magnitude larger
    for name, bound in zip(VARS, (1e-7, 1e-3, 10.0, 0.1)):
        assert np.max(np.abs(a[name] - b[name])) < bound, name


@pytest.mark.parametrize("variant", list(SCEN))
def test_cosimulation_converges_at_first_order(variant):
    """Jacobi with zero-order hold, on each variant's [regress] steps and horizon (see the scenario files and
    docs/verification.md for why those): the max error of z_s, zddot_s and P and the RMS error of the command shrink
    with an observed order in [0.8, 1.3] between successive steps."""
    sc = _load(variant)
    settings = regress.settings(sc)
    sc = sc.with_changes(stop_time=settings.horizon, extrapolation="zoh")  # the shipped files: linear
    result = regress.regress(sc, settings.steps)
    rows = result["rows"]
    assert all(r["complete"] for r in rows)
    for prev, row in zip(rows, rows[1:]):
        for v in VARS:
            norm = "rms" if v == "controller.u" else "max"
            if variant == "passive" and v == "controller.u":
                assert row[v]["max"] == 0.0
                continue
            e0, e1 = prev[v][norm], row[v][norm]
            order = np.log(e0 / e1) / np.log(prev["step"] / row["step"])
            assert 0.8 <= order <= 1.3, (
                f"{v} ({norm}) order {order:.2f} between h = {prev['step']} and {row['step']}"
            )


def test_regress_command_table_plot_and_threshold_exit(tmp_path, capsys):
    sc = ROOT / "scenarios" / "paper-sine-passive.toml"
    out = tmp_path / "reg"
    code = main(
        [
            "regress",
            str(sc),
            "--horizon",
            "0.4",
            "--steps",
            "4e-3,2e-3",
            "--out",
            str(out),
            "--quiet",
            "--threshold",
            "plant.z_s=1e-9",
        ]
    )
    captured = capsys.readouterr()
    assert code == 1 and "regression threshold exceeded: plant.z_s" in captured.err
    assert (
        "| 0.004 |" in captured.out and (out / "regress.png").is_file() and (out / "regress.json").is_file()
    )
    assert (
        main(
            [
                "regress",
                str(sc),
                "--horizon",
                "0.4",
                "--steps",
                "4e-3,2e-3",
                "--out",
                str(out),
                "--quiet",
                "--overwrite",  # the folder holds the first run's files: it belongs to one run at a time
                "--threshold",
                "plant.z_s=1",
            ]
        )
        == 0
    )


def test_committed_baseline_still_holds():
    """The paper scenario's reference (10 s) against tests/data. Stated tolerance: 1e-7 m, 1e-4 m/s^2, 0.1 Pa,
    1e-2 V on the 10 ms samples and 1e-6 relative on the metrics. Refresh on purpose with `make baseline`."""
    from pneucosim.orchestrator.studies import metrics

    sc = scenario.load(ROOT / "scenarios" / "paper-sine.toml")
    result = reference.simulate(sc)
    stored, meta = regression_baseline.read(ROOT / "tests" / "data", sc.name)
    every = round(regression_baseline.PERIOD / sc.output_interval)
    np.testing.assert_array_equal(result.signals["time"][::every], stored["time"])
    for name, tol in zip(regression_baseline.SIGNALS, (1e-7, 1e-4, 0.1, 1e-2)):
        np.testing.assert_allclose(
            result.signals[name][::every], stored[name], rtol=0, atol=tol, err_msg=name
        )
    m = metrics.compute(result.signals)
    for key, value in meta["metrics"].items():
        if isinstance(value, float) and key in m:
            assert m[key] == pytest.approx(value, rel=1e-6), key


@pytest.mark.integration
def test_reference_and_cosimulation_count_the_guard_alike():
    """The reference counts the controller's events too (it used to report 0): on the paper scenario, where
    the theta_G guard is active about half the time, the fraction of time it is active agrees with the
    co-simulation's as shipped (h = 0.125 ms, the command held; measured 0.540 and 0.548)."""
    from pneucosim.orchestrator.studies import cosim

    base = scenario.load(ROOT / "scenarios" / "paper-sine.toml").with_changes(stop_time=3.0)
    ref = reference.simulate(base).signals
    co = cosim.simulate(base).signals
    samples = len(ref["time"]) - 1
    ref_fraction = ref["controller.guard_active"][-1] / samples
    co_fraction = co["controller.guard_active"][-1] * base.step / 3.0  # one count per sub-step, the step here
    assert 0.3 < ref_fraction < 0.8
    assert abs(ref_fraction - co_fraction) < 0.02, (ref_fraction, co_fraction)
    assert np.all(np.diff(ref["controller.guard_active"]) >= 0)
    assert ref["controller.guard_active"][0] == 0


def test_the_reference_reads_its_parameters_with_no_fmu_built_or_read(tmp_path, monkeypatch):
    """The reference takes its parameters through the schema from the SSD and the scenario: its system may
    name FMUs that do not exist, nothing is built, and it gives the shipped scenario's numbers bit for bit;
    a bad value is refused by the component's dataclass, the one check on the way."""
    from pneucosim.controller.params import ControllerGains
    from pneucosim.fmus.wrappers import builder, native_build
    from pneucosim.orchestrator.engine import archive
    from pneucosim.orchestrator.engine.errors import ScenarioError
    from pneucosim.orchestrator.studies import cosim

    shipped = cosim.load(ROOT / "scenarios" / "paper-sine.toml").with_changes(stop_time=0.5)
    want = reference.simulate(shipped).signals
    (tmp_path / "empty").mkdir()
    ssd = (ROOT / "scenarios" / "paper-loop.ssd").read_text().replace("../fmus/build/", "empty/")
    (tmp_path / "loop.ssd").write_text(ssd)
    toml = (ROOT / "scenarios" / "paper-sine.toml").read_text().replace('"paper-loop.ssd"', '"loop.ssd"')
    (tmp_path / "s.toml").write_text(toml)

    def refuse(*args, **kwargs):
        raise AssertionError("the reference built or read an FMU")

    for module, name in (
        (builder, "ensure_built"),
        (native_build, "ensure_built"),
        (archive, "check_archive"),
    ):
        monkeypatch.setattr(module, name, refuse)
    checks = []
    post_init = ControllerGains.__post_init__
    monkeypatch.setattr(ControllerGains, "__post_init__", lambda g: (checks.append(g), post_init(g))[1])
    sc = cosim.load(tmp_path / "s.toml", build=False).with_changes(stop_time=0.5)
    assert sc.record is None  # no FMU to read the default from: the reference knows the paper loop's
    got = reference.simulate(sc)
    assert got.complete and list(got.signals) == list(want)
    for name in want:
        assert got.signals[name].tobytes() == want[name].tobytes(), name
    assert len(checks) == 1  # the schema's check, once; nothing validates the gains again
    with pytest.raises(ScenarioError, match=r"parameters.controller: ControllerGains.k1 = -1.0: must be > 0"):
        reference.build(sc.with_changes(parameters={"controller": {"k1": -1.0}}))


def test_the_reference_refuses_an_output_the_loop_does_not_have():
    from pneucosim.orchestrator.engine.errors import ScenarioError

    sc = _load("passive").with_changes(record=("plant.z_s", "plant.nothing"))
    with pytest.raises(ScenarioError, match=r"'plant.nothing' is not an output of the paper loop"):
        reference.build(sc)


def test_the_reference_asks_an_fmu_named_otherwise_for_its_model(tmp_path):
    """A study's copies of the FMUs named after their instances (``plant.fmu``): the model is the one their
    model descriptions name, and the reference is the shipped one's."""
    import shutil

    from pneucosim.orchestrator.studies import cosim

    shipped = cosim.load(ROOT / "scenarios" / "paper-sine-passive.toml")
    ssd = (ROOT / "scenarios" / "paper-loop.ssd").read_text()
    for name, model in (("road", "RoadProfile"), ("plant", "PneumaticQuarterCar"),
                        ("controller", "AdaptiveFuzzyController"), ("valve", "ProportionalValve")):  # fmt: skip
        shutil.copy(ROOT / "fmus" / "build" / f"{model}.fmu", tmp_path / f"{name}.fmu")
        ssd = ssd.replace(f"../fmus/build/{model}.fmu", f"{name}.fmu")
    (tmp_path / "loop.ssd").write_text(ssd)
    loop = reference.build(shipped.with_changes(system=tmp_path / "loop.ssd"))
    want = reference.build(shipped)
    assert loop.roles == want.roles and loop.record == want.record
    assert (loop.pp, loop.vp, loop.g) == (want.pp, want.vp, want.g)
