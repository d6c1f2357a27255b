"""Independent FMI tool chains to check pneucosim against, on the same FMUs: libcosim (libcosimpy), fmpy's
Rust container FMU and fmu-manipulation-toolbox's C container FMU. Test tooling (the tests and benchmarks use
it; pneucosim itself never does); the third-party packages are imported lazily.

libcosim's fixed-step algorithm and both containers' parallel mode are Jacobi-like (each FMU gets the
others' outputs from the previous step), so they are compared with ``algorithm = "jacobi"``; the toolbox's
``sequential`` mode steps the FMUs in the listed order, like pneucosim's Gauss-Seidel.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pneucosim.orchestrator.engine.scenario import Scenario


def libcosim_request(scenario: Scenario, system, params: dict, *, record=None) -> dict:
    """The request for ``host_script.libcosim``: the same FMUs, connections and parameters, given to libcosim
    one by one through its C API."""
    return {
        "fmus": [(c.name, str(c.source)) for c in system.components],
        "parameters": [[comp, k, v] for comp, values in params.items() for k, v in values.items()],
        "connections": [[k.src, k.src_var, k.dst, k.dst_var] for k in system.connections],
        "step_ns": round(scenario.step * 1e9),
        "steps": scenario.n_steps,
        "record": list(record or scenario.record),
    }


def run_libcosim(scenario: Scenario, system, params: dict, *, record=None) -> dict:
    """libcosim in this process (benchmarks; the tests run it in a clean host): name -> samples."""
    from tests import host_script

    out = host_script.libcosim(libcosim_request(scenario, system, params, record=record))
    return {"time": scenario.start_time + np.arange(scenario.n_steps + 1) * scenario.step} | {
        k: np.asarray(v) for k, v in out.items()
    }


def fmpy_container(system, mds: dict, record, step: float, path: Path) -> Path:
    """An ``fmpy.container_fmu`` (Rust, parallel doStep) of the system's FMUs exposing ``record`` as outputs.

    fmpy 0.3.32 writes connection types as "Real" where its binary reads "Float64"; the configuration is
    patched accordingly. The container's variable 0 must be ``time``.
    """
    import tempfile

    from fmpy.container_fmu import Configuration
    from fmpy.container_fmu.cli import create_container_fmu
    from fmpy.container_fmu.config import Component, Connection
    from fmpy.model_description import (
        CoSimulation,
        DefaultExperiment,
        ModelDescription,
        ModelVariable,
        Unknown,
    )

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
    # every output, and (being calculated) every output as an initial unknown, depending on no input
    md.outputs = [Unknown(variable=mv, dependencies=[]) for mv in mappings]
    md.initialUnknowns = [Unknown(variable=mv, dependencies=[]) for mv in mappings]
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
        _rewrite(Path(tmp) / "c.fmu", path, {"resources/container.json": _float64_connections})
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
        _rewrite(folder / path.name, path, {"modelDescription.xml": _calculated_outputs})
    return path


def _rewrite(src: Path, dst: Path, edits: dict) -> None:
    """Copy the archive ``src`` to ``dst``, passing the members named in ``edits`` through their function."""
    import zipfile

    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            zout.writestr(item, edits[item.filename](data) if item.filename in edits else data)


def _float64_connections(data: bytes) -> bytes:
    """fmpy 0.3.32's container configuration names Real connections "Real"; its binary reads "Float64"."""
    import json

    cfg = json.loads(data)
    for c in cfg["connections"]:
        c["variableType"] = {"Real": "Float64", "Integer": "Int32"}.get(c["variableType"], c["variableType"])
    return json.dumps(cfg, indent=2).encode()


def _calculated_outputs(data: bytes) -> bytes:
    """The toolbox's outputs declared as computed (``pneucosim export-fmu`` writes its containers so too)."""
    from pneucosim.orchestrator.studies.fmu_export import _calculated_outputs as calculated

    return calculated(data)
