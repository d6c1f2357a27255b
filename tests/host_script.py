"""Runs inside a clean host (see ``clean_host.py``): an interpreter where pneucosim is not installed and the
checkout is not on ``sys.path``, with only fmpy, libcosimpy and numpy from the package index. It imports
nothing of pneucosim and of the tests: it drives what the FMUs ship, through third-party tools alone.

    python -I host_script.py JOB REQUEST.json RESULT.json

``JOB`` is one of the functions in ``JOBS``; each reads its request (JSON) and writes its result (JSON, floats
as their shortest repr, so values come back bit for bit). The process leaves through ``os._exit``: pythonfmu's
binaries can abort an interpreter's normal shutdown once numpy was imported inside an FMU.
"""

import importlib.util
import json
import os
import sys


def _no_pneucosim():
    """Fail loudly if anything of the checkout or an installed pneucosim could be imported here."""
    visible = [m for m in ("pneucosim", "fmus", "controller", "orchestrator") if importlib.util.find_spec(m)]
    if visible:
        raise RuntimeError(f"not a clean host: {visible} importable from {sys.path}")


def _instantiate(path, name):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(path)
    fmu = FMU2Slave(
        guid=md.guid,
        unzipDirectory=extract(path),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName=name,
    )
    fmu.instantiate()
    return fmu, {v.name: v.valueReference for v in md.modelVariables}


def standalone(req):
    """Instantiate every FMU of ``req["fmus"]`` (name -> path) in the listed order, all in this process, then
    step each alone with constant inputs; return each one's outputs at every step and the modules loaded."""
    fmus = {name: _instantiate(path, name) for name, path in req["fmus"]}
    for fmu, _ in fmus.values():
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
    out = {}
    h, n = req["step"], req["steps"]
    for name, (fmu, vr) in fmus.items():
        inputs = req["inputs"].get(name, {})
        fmu.setReal([vr[k] for k in inputs], list(inputs.values()))
        refs = [vr[k] for k in req["outputs"][name]]
        rows = []
        for k in range(n):
            fmu.doStep(currentCommunicationPoint=k * h, communicationStepSize=h)
            rows.append(fmu.getReal(refs))
        out[name] = rows
    for fmu, _ in fmus.values():
        fmu.terminate()
        fmu.freeInstance()
    return {
        "outputs": out,
        "modules": sorted(m.split(".")[0] for m in sys.modules if m.startswith("pneucosim")),
    }


def source_fmu(req):
    """A source FMU: ``req["fmu"]`` extracted, its ``binaries/`` removed, compiled here by fmpy from
    ``sources/`` (``fmpy.build.build_platform_binary``, CMake and the host's C compiler), then stepped alone
    with the sampled input ``req["input"]`` = (name, values); the outputs at every step, and the binaries
    fmpy made."""
    import shutil

    from fmpy import extract, read_model_description
    from fmpy.build import build_platform_binary
    from fmpy.fmi2 import FMU2Slave

    unzip = extract(req["fmu"])
    shutil.rmtree(os.path.join(unzip, "binaries"))
    build_platform_binary(unzip)
    built = sorted(
        os.path.relpath(os.path.join(r, f), unzip)
        for r, _, fs in os.walk(os.path.join(unzip, "binaries"))
        for f in fs
    )
    md = read_model_description(unzip)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName="source")  # fmt: skip
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    name, values = req["input"]
    refs = [vr[k] for k in req["outputs"]]
    h, rows = req["step"], []
    for k, value in enumerate(values):
        fmu.setReal([vr[name]], [value])
        fmu.doStep(currentCommunicationPoint=k * h, communicationStepSize=h)
        rows.append(fmu.getReal(refs))
    fmu.terminate()
    fmu.freeInstance()
    return {"outputs": rows, "binaries": built}


def instances(req):
    """Instantiate, step and free every FMU of ``req["fmus"]`` ``req["n"]`` times (and that many at once), then
    count, for each FMU's slave module, the references to its namespace against the objects that hold it. The
    process then leaves through the interpreter's normal shutdown (``EXIT_NORMALLY``): an under-count frees a
    live namespace there."""
    import gc

    for name, path in req["fmus"]:
        for _ in range(req["n"]):
            fmu, _ = _instantiate(path, name)
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
            fmu.exitInitializationMode()
            fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)
            fmu.terminate()
            fmu.freeInstance()
        many = [_instantiate(path, f"{name}{i}")[0] for i in range(req["n"])]
        for fmu in many:
            fmu.freeInstance()
    counts, models = {}, {name for name, _ in req["fmus"]}
    for module in list(sys.modules.values()):
        if module.__name__.rsplit("_", 1)[0] in models:  # the slave modules, <Model>_<tag>
            namespace = module.__dict__
            counts[module.__name__] = [sys.getrefcount(namespace) - 1, len(gc.get_referrers(namespace))]
    return counts


#: jobs after which the process exits through the interpreter's shutdown, not os._exit
EXIT_NORMALLY = {"instances"}


def step(req):
    """One FMU (a container) through fmpy's FMI 2.0 API, stepped the way pneucosim's master and libcosim count
    time: ``t_n = n*h_ns/1e9`` from integer nanoseconds, each step ``t_{n+1} - t_n`` (fmpy's own
    ``simulate_fmu`` passes ``n*h``, which rounds differently: 9*0.001 = 0.009000000000000001). The outputs at
    ``t_0 .. t_n``."""
    fmu, vr = _instantiate(req["fmu"], "fmu")
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    refs = [vr[name] for name in req["outputs"]]
    h_ns, n = req["step_ns"], req["steps"]
    rows = [fmu.getReal(refs)]
    for k in range(n):
        t, t_next = k * h_ns / 1e9, (k + 1) * h_ns / 1e9
        fmu.doStep(currentCommunicationPoint=t, communicationStepSize=t_next - t)
        rows.append(fmu.getReal(refs))
    fmu.terminate()
    fmu.freeInstance()
    return {name: [row[i] for row in rows] for i, name in enumerate(req["outputs"])}


def simulate(req):
    """``fmpy.simulate_fmu`` of one FMU (a container, or the controller from a CSV): the recorded outputs."""
    from fmpy import simulate_fmu
    from fmpy.util import read_csv

    result = simulate_fmu(
        req["fmu"],
        stop_time=req["stop_time"],
        step_size=req["step"],
        output_interval=req["step"],
        output=req["outputs"],
        input=read_csv(req["input"]) if req.get("input") else None,
    )
    return {name: [float(x) for x in result[name]] for name in result.dtype.names}


def libcosim(req):
    """libcosim on an SSP archive (``req["ssp"]``), or on FMUs with connections and initial values set through
    its API: the time series of ``req["record"]`` at every macro step, the first n + 1 samples."""
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.WARNING)
    h_ns, n = req["step_ns"], req["steps"]
    if req.get("ssp"):
        ex = CosimExecution.from_ssp_file(ssp_path=req["ssp"])
        index = {name: ex.slave_index_from_instance_name(name) for name in req["instances"]}
    else:
        ex = CosimExecution.from_step_size(step_size=h_ns)
        index = {
            name: ex.add_local_slave(local_slave=CosimLocalSlave(fmu_path=path, instance_name=name))
            for name, path in req["fmus"]
        }
    vr = {c: {v.name.decode(): v.reference for v in ex.slave_variables(i)} for c, i in index.items()}
    setters = {
        "float": ex.real_initial_value,
        "int": ex.integer_initial_value,
        "bool": ex.boolean_initial_value,
        "str": ex.string_initial_value,
    }
    for comp, name, value in req.get("parameters", []):
        setters[type(value).__name__](index[comp], vr[comp][name], value)
    for src, src_var, dst, dst_var in req.get("connections", []):
        ex.connect_real_variables(index[src], vr[src][src_var], index[dst], vr[dst][dst_var])
    obs = CosimObserver.create_time_series(buffer_size=n + 10)
    ex.add_observer(observer=obs)
    for var in req["record"]:
        comp, name = var.split(".", 1)
        obs.start_time_series(index[comp], vr[comp][name], CosimVariableType.REAL)
    # libcosimpy drops the last sample of a series: run one step past the stop time, keep n + 1 samples
    ex.simulate_until(target_time=n * h_ns + h_ns)
    out = {}
    for var in req["record"]:
        comp, name = var.split(".", 1)
        _, steps, samples = obs.time_series_real_samples(
            index[comp], vr[comp][name], from_step=0, sample_count=n + 3
        )
        if len(samples) < n + 1 or list(steps[: n + 1]) != list(range(n + 1)):
            raise RuntimeError(f"libcosim returned {len(samples)} samples of {var} for {n + 1} steps")
        out[var] = [float(x) for x in samples[: n + 1]]
    return out


JOBS = {
    "standalone": standalone,
    "step": step,
    "simulate": simulate,
    "libcosim": libcosim,
    "source_fmu": source_fmu,
    "instances": instances,
}

if __name__ == "__main__":
    job, request, result = sys.argv[1:4]
    try:
        _no_pneucosim()
        with open(request) as f:
            answer = JOBS[job](json.load(f))
        with open(result, "w") as f:
            json.dump(answer, f)
        code = 0
    except BaseException:
        import traceback

        traceback.print_exc()
        code = 1
    sys.stdout.flush()
    sys.stderr.flush()
    if job in EXIT_NORMALLY:
        sys.exit(code)
    os._exit(code)
