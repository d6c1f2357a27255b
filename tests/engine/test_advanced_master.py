"""Multi-rate stepping, master-side input extrapolation and the adaptive step with rollback, on the real FMUs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pneucosim.fmus.wrappers.builder import build_script
from pneucosim.orchestrator.cli import main
from pneucosim.orchestrator.engine import algorithms, cosimulation, scenario
from pneucosim.orchestrator.engine.adaptive import AdaptiveJacobi
from pneucosim.orchestrator.engine.master import Algorithm
from pneucosim.orchestrator.studies import cosim, reference

from tests.fault_system import SSD

pytestmark = pytest.mark.integration
ROOT = Path(__file__).resolve().parents[2]
REC = ("plant.z_s", "plant.P", "controller.u", "valve.mdot")


def _seen(monkeypatch) -> list:
    """The algorithms the engine builds from here on, in order."""
    made = []

    def make(sc, cs):
        made.append(built := make_algorithm(sc, cs))
        return built

    make_algorithm = cosimulation.make_algorithm
    monkeypatch.setattr(cosimulation, "make_algorithm", make)
    return made


def _load(name, **changes):
    """A shipped scenario, with zero-order hold unless told (the files ship linear extrapolation): each test
    here sets the method it is about on top of the plain Jacobi loop."""
    changes.setdefault("extrapolation", "zoh")
    changes.setdefault("step", 1e-3)  # the step these tests were made at (paper-sine ships 0.125 ms)
    return scenario.load(ROOT / "scenarios" / f"{name}.toml").with_changes(**changes)


def test_multirate_with_all_rates_equal_is_single_rate_bit_for_bit():
    sc = _load("paper-sine", stop_time=0.5, record=REC)
    single = cosim.simulate(sc).signals
    rates = cosim.simulate(
        sc.with_changes(rates={"road": 1, "plant": 1, "controller": 1, "valve": 1})
    ).signals
    for name in REC:
        np.testing.assert_array_equal(rates[name], single[name], err_msg=name)


def test_multirate_plant_at_half_the_controller_step():
    sc = _load("paper-sine-backstepping", stop_time=0.5, step=5e-4, output_interval=5e-4, record=REC)
    multi = cosim.simulate(sc.with_changes(rates={"road": 2, "controller": 2, "valve": 2}))
    assert multi.complete
    u = multi.signals["controller.u"]
    # the 1 ms controller's output changes at t = 0, 1, 2 ms ... and is held over the plant's two 0.5 ms steps
    assert np.all(u[0:-1:2] == u[1::2]) and np.any(u[1:-1:2] != u[2::2])
    z = multi.signals["plant.z_s"]
    assert np.all(z[1::2] != z[2::2])  # the plant moves every 0.5 ms
    fast = cosim.simulate(sc).signals["plant.z_s"]
    slow = cosim.simulate(sc.with_changes(step=1e-3, output_interval=1e-3)).signals["plant.z_s"]
    # between the all-0.5 ms and the all-1 ms runs
    assert np.max(np.abs(z[::2] - fast[::2])) < np.max(np.abs(slow - fast[::2]))


@pytest.mark.parametrize("variant", ["passive", "backstepping"])
def test_linear_extrapolation_raises_the_order_from_one_to_two(variant):
    """Every input extrapolated, the command too: order 2. With the command held, as its kind asks, the
    sampled command's error is of order 1 where there is a command (backstepping), none where it is zero."""
    sc = _load(f"paper-sine-{variant}", stop_time=2.0, output_interval=4e-3, record=("plant.z_s",))
    ref = reference.simulate(sc.with_changes(step=4e-3)).signals["plant.z_s"]
    steps = (2e-3, 1e-3, 5e-4)
    held = (1.8, 2.3) if variant == "passive" else (0.8, 1.3)
    for ext, per_input, (lo, hi) in (
        ("zoh", {}, (0.8, 1.3)),
        ("linear", {"valve.u": "linear"}, (1.8, 2.3)),
        ("linear", {}, held),
    ):
        changes = {"extrapolation": ext, "extrapolate": per_input}
        errs = [
            np.max(np.abs(cosim.simulate(sc.with_changes(step=h, **changes)).signals["plant.z_s"] - ref))
            for h in steps
        ]
        orders = [np.log(a / b) / np.log(2) for a, b in zip(errs, errs[1:])]
        assert all(lo <= o <= hi for o in orders), (ext, per_input, errs, orders)


def test_rollback_restores_every_fmu_exactly(monkeypatch):
    """An adaptive run with rejections equals a straight replay of its accepted steps: what a rejected step
    did to every FMU (the controller's 51 states included) is undone exactly."""
    sc = _load(
        "paper-sine",
        stop_time=0.2,
        output_interval=4e-3,
        algorithm="adaptive",
        extrapolation="linear",
        record=REC,
        adaptive={"rtol": 1e-2, "atol": 1e-5, "h_min": 1e-5, "h_max": 2e-3, "safety": 0.9},
    )
    made = _seen(monkeypatch)
    first = cosim.simulate(sc)
    alg = made[0][0]
    rejected = [i for i, (*_, ok, _) in enumerate(alg.steps) if not ok]
    assert first.complete and len(rejected) >= 4 and max(rejected) > 20  # not only the first steps'
    accepted = [h_ns for *_, ok, h_ns in alg.steps if ok]

    class Replay(AdaptiveJacobi):
        """The accepted steps, in order, in place of the step controller's."""

        def _step_size(self):
            return accepted[self.n]

    monkeypatch.setitem(algorithms.ALGORITHMS, "adaptive", Replay)
    second = cosim.simulate(sc)
    assert all(ok for *_, ok, _ in made[1][0].steps) and made[1][0].n == len(accepted)
    for name in ("time",) + REC:
        np.testing.assert_array_equal(second.signals[name], first.signals[name], err_msg=name)


def test_a_failed_adaptive_run_reports_the_time_it_reached(tmp_path):
    """The fault FMU (with state, so the step can roll back) fails in ``fmi2DoStep`` from t = 50.3 ms on: the
    run stands at the accepted point the failing step started from, and says so, between output rows."""
    fault = build_script(
        ROOT / "tests" / "fault_fmus" / "fault_injector_fmu.py",
        tmp_path / "FaultInjector.fmu",
        needsExecutionTool=False,
        canGetAndSetFMUstate=True,
    )
    (tmp_path / "faults.ssd").write_text(
        SSD.format(build=(ROOT / "fmus" / "build").as_posix(), fault=fault.as_posix())
    )
    (tmp_path / "fault.toml").write_text("""system = "faults.ssd"
experiment = { stop_time = 0.2 }
master = { algorithm = "adaptive", step = 1e-3 }
output = { interval = 4e-3, variables = ["plant.z_s", "fault.mdot"] }
parameters.fault = { mode = "raise", at = 0.0503 }
""")
    run = cosim.simulate(scenario.load(tmp_path / "fault.toml"), out_dir=tmp_path / "out")
    fault_event = run.metadata["events"][-1]
    assert not run.complete and fault_event["call"] == "fmi2DoStep" and fault_event["instance"] == "fault"
    until, t = run.metadata["run"]["simulated_until"], run.signals["time"]
    assert until == fault_event["time"] and 0.0503 <= until < 0.0503 + 4e-3
    assert t[-1] == 0.048 and t[-1] < until < t[-1] + 4e-3  # past the last output row, before the next
    assert run.metadata["run"]["steps_done"] > len(t)  # accepted steps, several per output row


def test_adaptive_run_records_its_steps_and_reaches_zoh_accuracy_with_fewer_steps(tmp_path):
    sc = _load("paper-sine-backstepping", stop_time=2.0, output_interval=4e-3, record=("plant.z_s",))
    ref = reference.simulate(sc.with_changes(step=4e-3)).signals["plant.z_s"]
    zoh = cosim.simulate(sc.with_changes(step=1e-3)).signals["plant.z_s"]
    ad = sc.with_changes(
        algorithm="adaptive",
        extrapolation="linear",
        adaptive={"rtol": 0.1, "atol": 1e-4, "h_min": 1e-5, "h_max": 4e-3, "safety": 0.9},
    )
    run = cosim.simulate(ad, out_dir=tmp_path)
    summary = run.metadata["adaptive"]
    assert (tmp_path / "steps.csv").read_text().count("\n") == summary["accepted"] + summary["rejected"] + 1
    assert np.max(np.abs(run.signals["plant.z_s"] - ref)) < np.max(np.abs(zoh - ref))
    assert summary["accepted"] + summary["rejected"] < 2000  # fewer attempts than ZOH's 2000 steps


def test_bad_master_options_are_refused(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text(f"""system = "{(ROOT / "scenarios" / "paper-loop.ssd").as_posix()}"
[master]
algorithm = "gauss-seidel"
extrapolation = "cubic"
rates = {{ plant = 0, tyre = 2 }}
adaptive = {{ rtol = -1, bogus = 2 }}
""")
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    for fragment in (
        "master.extrapolation = 'cubic'",
        "master.rates.plant = 0",
        "master.adaptive.rtol = -1",
        "master.adaptive.bogus: unknown key",
    ):
        assert fragment in err, err


def test_extrapolation_for_all_signals_at_once_is_the_per_input_one_bit_for_bit(monkeypatch):
    """Where every input extrapolates alike, Jacobi evaluates the polynomial once for all signals
    (``Algorithm.extrapolated``): the same bits as the per-input path it replaces."""
    # every input alike: the command, which its kind would hold, extrapolated too
    sc = _load(
        "paper-sine", stop_time=2.0, extrapolation="linear", extrapolate={"valve.u": "linear"}, record=REC
    )
    made = _seen(monkeypatch)
    fast = cosim.simulate(sc)
    monkeypatch.setattr(Algorithm, "_uniform_weights", lambda self: None)
    slow = cosim.simulate(sc)
    assert fast.complete and slow.complete
    assert made[0][0].uniform is not None and made[1][0].uniform is None
    for name in REC:
        np.testing.assert_array_equal(fast.signals[name], slow.signals[name], err_msg=name)
    quadratic = cosim.simulate(sc.with_changes(extrapolation="quadratic"))
    assert not np.array_equal(quadratic.signals["plant.z_s"], fast.signals["plant.z_s"])
