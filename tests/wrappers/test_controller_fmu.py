"""The controller FMU: valid, identical to the in-process controller, complete state for rollback."""

from __future__ import annotations

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.validation import validate_fmu
from pneucosim import controller as ctl
from pneucosim.orchestrator.engine.fmi import FmuSlave

from tests import plain_loop

pytestmark = pytest.mark.integration
H = 1e-3


def test_controller_fmu_validates(fmu_dir):
    assert validate_fmu(str(fmu_dir / "AdaptiveFuzzyController.fmu")) == []


@pytest.mark.parametrize("variant", ["proposed", "back_cfc"])
def test_recorded_input_reproduces_in_process_command(fmu_dir, variant):
    rec, _ = plain_loop.run("passive", 1.0)  # a z_s record with transient and road response
    z = rec["z_s"]
    signal = np.zeros(len(z), dtype=[("time", float), ("z_s", float)])
    signal["time"], signal["z_s"] = rec["t"], z
    start = {"variant": variant}
    result = simulate_fmu(
        str(fmu_dir / "AdaptiveFuzzyController.fmu"),
        stop_time=rec["t"][-1],
        step_size=H,
        output_interval=H,
        input=signal,
        start_values=start,
        output=["u"],
    )
    g = ctl.ControllerGains(**start)
    # the inputs left unset keep their start values: the bellow pressure P at the nominal equilibrium
    from pneucosim.fmus.wrappers.adaptive_fuzzy_controller_fmu import P_EQUILIBRIUM

    y = ctl.measurement((z[0], 0.0, 0.0, 0.0, 0.0, P_EQUILIBRIUM), g)
    s = ctl.init(g, y, 0.0)
    expected = [ctl.outputs(s, y, 0.0, g)[0]]
    for k in range(len(z) - 1):
        y = ctl.measurement((z[k], 0.0, 0.0, 0.0, 0.0, P_EQUILIBRIUM), g)
        u, s = ctl.step(s, y, k * H, H, g)
        expected.append(u)
    expected = np.array(expected)
    # fmpy sets the input at t_k, steps, then records u(t_k+1) computed with the held input z(t_k)
    np.testing.assert_allclose(result["u"], expected, rtol=1e-12, atol=1e-12 * np.max(np.abs(expected)))


def test_get_set_fmu_state_replays_identically(fmu_dir):
    s = FmuSlave(fmu_dir / "AdaptiveFuzzyController.fmu", "ctrl")
    try:
        s.setup(0.0, None)
        s.enter_init()
        s.exit_init()
        vrs_in, n_in, u_in, p_in = s.buffers(["z_s"])
        names = ["u", "xhat1", "xhat2", "xhat5", "theta2_norm", "theta3_norm", "thetaG_norm", "guard_active"]
        vrs_out, n_out, y, p_out = s.buffers(names)

        def run(k0):
            out = []
            for k in range(k0, k0 + 100):
                u_in[0] = 0.05 * np.exp(-k * H) * np.cos(7 * k * H)
                s.set_real(vrs_in, n_in, u_in, p_in)
                s.do_step(k * H, H)
                s.get_real(vrs_out, n_out, y, p_out)
                out.append(y.copy())
            return np.array(out)

        run(0)
        state = s.get_state()
        first = run(100)
        s.set_state(state)
        second = run(100)
        blob = s.fmu.serializeFMUstate(state)  # the serialized form restores the same state
        s.free_state(state)
        restored = s.fmu.deSerializeFMUstate(blob)
        s.set_state(restored)
        third = run(100)
        s.free_state(restored)
        np.testing.assert_array_equal(first, second)
        np.testing.assert_array_equal(first, third)
        assert np.any(first[:, 4] > 0)  # the adaptive weights really moved, so the state was non-trivial
    finally:
        s.close()


@pytest.fixture(scope="module")
def native_fmu_dir(tmp_path_factory):
    """The native FMUs, built for this module (about 6 s)."""
    from pneucosim.fmus.wrappers import native_build

    out = tmp_path_factory.mktemp("native")
    native_build.build(out)
    return out


@pytest.mark.parametrize("kind", ["pythonfmu", "native"])
@pytest.mark.parametrize("variant", ctl.VARIANTS)
def test_the_controller_fmu_alone_gives_the_command_of_pneucosim_run(request, kind, variant):
    """A tool that loads the controller FMU and sets nothing but ``variant`` gets the controller ``pneucosim
    run`` runs: each variant's Table 2 values are the FMU's own defaults, applied by no layer above it. The
    FMU is driven with fmpy alone by the plant outputs the run recorded (zero-order hold, so the run's
    controller saw exactly these), on the run's time grid; every command is the run's, bit for bit."""
    import pneucosim
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    run = pneucosim.run(  # at 1 ms, a row a step (paper-sine ships at 0.125 ms and records every 1 ms)
        "scenarios/paper-sine.toml", stop_time=0.1, extrapolation="zoh", step=1e-3,
        parameters={"controller": {"variant": variant}},
    )  # fmt: skip
    folder = request.getfixturevalue("native_fmu_dir" if kind == "native" else "fmu_dir")
    fmu = folder / "AdaptiveFuzzyController.fmu"
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    inputs = ["z_s", "zdot_s", "z_u", "zdot_u", "x5", "P"]
    slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu)), modelIdentifier=
                      md.coSimulation.modelIdentifier, instanceName="alone")  # fmt: skip
    slave.instantiate()
    try:
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.setString([vr["variant"]], [variant])
        y = np.column_stack([run.signals[f"plant.{n}"] for n in inputs])
        slave.setReal([vr[n] for n in inputs], list(y[0]))
        slave.exitInitializationMode()
        u = [slave.getReal([vr["u"]])[0]]
        t = run.signals["time"]
        for k in range(len(t) - 1):
            slave.setReal([vr[n] for n in inputs], list(y[k]))
            slave.doStep(currentCommunicationPoint=t[k], communicationStepSize=t[k + 1] - t[k])
            u.append(slave.getReal([vr["u"]])[0])
    finally:
        slave.terminate()
        slave.freeInstance()
    np.testing.assert_array_equal(np.array(u), run.signals["controller.u"])
