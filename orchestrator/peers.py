"""Independent FMI masters to check pneucosim against: libcosim (libcosimpy) on the same FMUs and
connections. Used by the tests and the benchmarks, never by a normal run; libcosimpy is imported lazily.

libcosim's fixed-step algorithm is Jacobi-like (each FMU gets the others' outputs from the previous step),
time is integer nanoseconds, and its observers sample after each step, so the result is comparable with
``pneucosim run`` using ``algorithm = "jacobi"``.
"""

from __future__ import annotations

import numpy as np

from orchestrator.scenario import Scenario


def run_libcosim(scenario: Scenario, system, params: dict, mds: dict, *, record=None) -> dict:
    """Run the system with libcosim from ``scenario.start_time`` to ``stop_time``; return recorded signals."""
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.WARNING)
    record = tuple(record or scenario.record)
    h_ns = round(scenario.step * 1e9)
    n = scenario.n_steps
    ex = CosimExecution.from_step_size(step_size=h_ns)
    index = {}
    for c in system.components:
        index[c.name] = ex.add_local_slave(
            local_slave=CosimLocalSlave(fmu_path=str(c.source), instance_name=c.name)
        )
    vr = {c: {v.name: v for v in mds[c].modelVariables} for c in index}
    for comp, values in params.items():
        for name, value in values.items():
            v = vr[comp][name]
            if v.type == "Real":
                ex.real_initial_value(index[comp], v.valueReference, float(value))
            elif v.type == "Integer":
                ex.integer_initial_value(index[comp], v.valueReference, int(value))
            elif v.type == "Boolean":
                ex.boolean_initial_value(index[comp], v.valueReference, bool(value))
            else:
                ex.string_initial_value(index[comp], v.valueReference, str(value))
    for k in system.connections:
        ex.connect_real_variables(
            index[k.src],
            vr[k.src][k.src_var].valueReference,
            index[k.dst],
            vr[k.dst][k.dst_var].valueReference,
        )
    obs = CosimObserver.create_time_series(buffer_size=n + 10)
    ex.add_observer(observer=obs)
    for var in record:
        comp, name = var.split(".", 1)
        obs.start_time_series(index[comp], vr[comp][name].valueReference, CosimVariableType.REAL)
    # libcosimpy trims one sample too many from the end of a series (it counts step 0 as an empty slot),
    # so run one step past the stop time and keep the first n + 1 samples
    ex.simulate_until(target_time=round(scenario.stop_time * 1e9) + h_ns)
    out = {"time": scenario.start_time + np.arange(n + 1) * scenario.step}
    for var in record:
        comp, name = var.split(".", 1)
        times, steps, samples = obs.time_series_real_samples(
            index[comp], vr[comp][name].valueReference, from_step=0, sample_count=n + 3
        )
        if len(samples) < n + 1 or list(steps[: n + 1]) != list(range(n + 1)):
            raise RuntimeError(f"libcosim returned {len(samples)} samples of {var} for {n + 1} steps")
        out[var] = np.asarray(samples[: n + 1], dtype=float)
    return out
