"""Independent FMI tool chains to check pneucosim against, on the same FMUs: libcosim (libcosimpy), fmpy's
Rust container FMU and fmu-manipulation-toolbox's C container FMU. Used by tests and benchmarks, never by a
normal run; the third-party packages are imported lazily.

libcosim's fixed-step algorithm and both containers' parallel mode are Jacobi-like (each FMU gets the
others' outputs from the previous step), so they are compared with ``algorithm = "jacobi"``; the toolbox's
``sequential`` mode steps the FMUs in the listed order, like pneucosim's Gauss-Seidel.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from orchestrator.scenario import Scenario


def _libcosim():
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.WARNING)


def _observe_and_run(ex, index: dict, variables: dict, scenario: Scenario, record) -> dict:
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimObserver import CosimObserver

    n = scenario.n_steps
    h_ns = round(scenario.step * 1e9)
    obs = CosimObserver.create_time_series(buffer_size=n + 10)
    ex.add_observer(observer=obs)
    for var in record:
        comp, name = var.split(".", 1)
        obs.start_time_series(index[comp], variables[comp][name].valueReference, CosimVariableType.REAL)
    # libcosimpy trims one sample too many from the end of a series (it counts step 0 as an empty slot),
    # so run one step past the stop time and keep the first n + 1 samples
    ex.simulate_until(target_time=round(scenario.stop_time * 1e9) + h_ns)
    out = {"time": scenario.start_time + np.arange(n + 1) * scenario.step}
    for var in record:
        comp, name = var.split(".", 1)
        _, steps, samples = obs.time_series_real_samples(
            index[comp], variables[comp][name].valueReference, from_step=0, sample_count=n + 3
        )
        if len(samples) < n + 1 or list(steps[: n + 1]) != list(range(n + 1)):
            raise RuntimeError(f"libcosim returned {len(samples)} samples of {var} for {n + 1} steps")
        out[var] = np.asarray(samples[: n + 1], dtype=float)
    return out


def run_libcosim(scenario: Scenario, system, params: dict, mds: dict, *, record=None) -> dict:
    """libcosim on the same FMUs, connections and parameters, built through its C API."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimSlave import CosimLocalSlave

    _libcosim()
    ex = CosimExecution.from_step_size(step_size=round(scenario.step * 1e9))
    index = {
        c.name: ex.add_local_slave(local_slave=CosimLocalSlave(fmu_path=str(c.source), instance_name=c.name))
        for c in system.components
    }
    vr = {c: {v.name: v for v in mds[c].modelVariables} for c in index}
    setters = {
        "Real": (ex.real_initial_value, float),
        "Integer": (ex.integer_initial_value, int),
        "Boolean": (ex.boolean_initial_value, bool),
        "String": (ex.string_initial_value, str),
    }
    for comp, values in params.items():
        for name, value in values.items():
            v = vr[comp][name]
            setter, kind = setters[v.type]
            setter(index[comp], v.valueReference, kind(value))
    for k in system.connections:
        ex.connect_real_variables(
            index[k.src],
            vr[k.src][k.src_var].valueReference,
            index[k.dst],
            vr[k.dst][k.dst_var].valueReference,
        )
    return _observe_and_run(ex, index, vr, scenario, tuple(record or scenario.record))


def run_libcosim_ssp(ssp: Path, scenario: Scenario, mds: dict, *, record=None) -> dict:
    """libcosim reading an SSP archive (``pneucosim export-ssp``) on its own."""
    from libcosimpy.CosimExecution import CosimExecution

    _libcosim()
    ex = CosimExecution.from_ssp_file(ssp_path=str(ssp))
    index = {name: ex.slave_index_from_instance_name(name) for name in mds}
    vr = {c: {v.name: v for v in mds[c].modelVariables} for c in mds}
    return _observe_and_run(ex, index, vr, scenario, tuple(record or scenario.record))


def fmpy_container(system, mds: dict, record, step: float, path: Path) -> Path:
    """An ``fmpy.container_fmu`` (Rust, parallel doStep) of the system's FMUs exposing ``record`` as outputs.

    fmpy 0.3.32 writes connection types as "Real" where its binary reads "Float64"; the configuration is
    patched accordingly. The container's variable 0 must be ``time``.
    """
    import json
    import tempfile

    from fmpy.container_fmu import Configuration
    from fmpy.container_fmu.cli import create_container_fmu
    from fmpy.container_fmu.config import Component, Connection
    from fmpy.model_description import CoSimulation, DefaultExperiment, ModelDescription, ModelVariable

    comps = {
        c.name: Component(name=c.name, filename=Path(c.source), modelDescription=mds[c.name])
        for c in system.components
    }
    var = {c: {v.name: v for v in mds[c].modelVariables} for c in comps}
    md = ModelDescription()
    md.fmiVersion = "2.0"
    md.modelName = "Container"
    md.guid = "{pneucosim-container}"
    md.instantiationToken = md.guid
    md.coSimulation = CoSimulation(modelIdentifier="container_fmu")
    md.coSimulation.fixedInternalStepSize = step
    md.defaultExperiment = DefaultExperiment(stepSize=str(step))
    time_var = ModelVariable(name="time", causality="independent", variability="continuous", type="Real")
    md.modelVariables.append(time_var)
    mappings = {}
    for name in record:
        comp, v = name.split(".", 1)
        mv = ModelVariable(name=name, causality="output", variability="continuous", type="Real")
        mv.initial = "calculated"
        md.modelVariables.append(mv)
        mappings[mv] = [(comps[comp], var[comp][v])]
    for i, v in enumerate(md.modelVariables):
        v.valueReference = i
    md.outputs = []
    conns = [
        Connection(
            startElement=comps[k.src],
            startConnectors=[var[k.src][k.src_var]],
            endElement=comps[k.dst],
            endConnectors=[var[k.dst][k.dst_var]],
        )
        for k in system.connections
    ]
    config = Configuration(
        parallelDoStep=False,
        modelDescription=md,
        components=list(comps.values()),
        connections=conns,
        variableMappings=mappings,
    )
    path = Path(path)
    with tempfile.TemporaryDirectory() as tmp:
        unzip = Path(tmp) / "container"
        unzip.mkdir()
        create_container_fmu(config, unzip, Path(tmp) / "c.fmu")
        import zipfile

        with (
            zipfile.ZipFile(Path(tmp) / "c.fmu") as zin,
            zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zout,
        ):
            for item in zin.infolist():
                data = zin.read(item.filename)
                if item.filename == "resources/container.json":
                    cfg = json.loads(data)
                    for c in cfg["connections"]:
                        c["variableType"] = {"Real": "Float64", "Integer": "Int32"}.get(
                            c["variableType"], c["variableType"]
                        )
                    data = json.dumps(cfg, indent=2).encode()
                zout.writestr(item, data)
    return path


def toolbox_container(system, record, step: float, path: Path, *, sequential: bool) -> Path:
    """An fmu-manipulation-toolbox container (C) of the system's FMUs exposing ``record`` as outputs.

    Default (parallel) mode is Jacobi; ``sequential`` steps the FMUs in the SSD's order (Gauss-Seidel).
    """
    import shutil
    import tempfile

    from fmu_manipulation_toolbox.assembly import AssemblyNode

    path = Path(path)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        names = {}
        for c in system.components:
            shutil.copy2(c.source, folder / c.source.name)
            names[c.name] = c.source.name
        node = AssemblyNode(path.name, step_size=step, sequential=sequential)
        for c in system.components:
            node.add_fmu(names[c.name])
        for k in system.connections:
            node.add_link(names[k.src], k.src_var, names[k.dst], k.dst_var)
        for name in record:
            comp, v = name.split(".", 1)
            node.add_output(names[comp], v, name)
        node.make_fmu(folder)
        shutil.move(folder / path.name, path)
    return path
