"""The native C FMUs (``pneucosim build --native``): one layout with the pythonfmu FMUs, valid FMUs with
sources and binaries, and the same bits as the pythonfmu FMUs in every shipped scenario."""

from __future__ import annotations

import dataclasses
import hashlib
import math
import shutil
import zipfile
from pathlib import Path

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu
from pneucosim.fmus.models import plant
from pneucosim.fmus.wrappers import layout, native_build
from pneucosim.orchestrator.cli import main

from tests import same_bits

ROOT = Path(__file__).resolve().parents[2]
NATIVE_SSD = ROOT / "scenarios" / "paper-loop-native.ssd"


def test_the_committed_layout_header_is_current():
    """layout.h is generated from the dataclasses: regenerate it (python -m pneucosim.fmus.wrappers.layout) after a
    change to a parameter or a variable."""
    assert (ROOT / "fmus" / "numerics" / "native" / "layout.h").read_text() == layout.render()


def test_a_reordered_or_renamed_field_changes_the_struct():
    """The struct is the dataclass's numeric fields by name and in order: a reorder or a rename cannot pass
    unseen (the kernels name fields, so a renamed one no longer compiles)."""
    fields = [(f.name, f.type, f) for f in dataclasses.fields(plant.PlantParams)]
    swapped = dataclasses.make_dataclass(
        "PlantParams",
        [(n, t, dataclasses.field(default=f.default)) for n, t, f in [fields[1], fields[0], *fields[2:]]],
    )
    renamed = dataclasses.make_dataclass(
        "PlantParams",
        [("m_s", fields[0][1], dataclasses.field(default=0.0))]
        + [(n, t, dataclasses.field(default=f.default)) for n, t, f in fields[1:]],
    )
    here = "\n".join(layout._struct(layout.COMPONENTS["plant"]))
    for other in (swapped, renamed):
        other.__module__ = plant.__name__
        assert "\n".join(layout._struct(layout.Component("Plant", other))) != here


def test_the_kernels_pack_parameters_as_the_layout_says():
    from pneucosim import controller as ctl
    from pneucosim.fmus.numerics import native

    g = ctl.ControllerGains(variant="lqr", k1=7.0)
    comp = layout.COMPONENTS["gains"]
    arr = native.params_array(g, "gains", lambda g: (g.g3_nominal, g.ppf_offset, g.x5_from_pressure))
    if arr is None:
        pytest.skip(f"no kernels here: {native.describe()}")
    assert list(arr) == comp.values(g)


@pytest.fixture(scope="module")
def native_fmus(tmp_path_factory) -> dict[str, Path]:
    """The four native FMUs, built for this test module (about 6 s: the tests that use them are integration)."""
    out = tmp_path_factory.mktemp("native")
    return {p.stem: p for p, _ in native_build.build(out)}


@pytest.mark.integration
def test_each_native_fmu_is_valid_with_sources_and_binaries(native_fmus):
    for model, path in native_fmus.items():
        assert validate_fmu(str(path)) == [], model
        names = zipfile.ZipFile(path).namelist()
        for source in (*native_build.SOURCES, "model.h"):
            assert f"sources/{source}" in names
        assert f"binaries/linux64/{model}.so" in names
        md = read_model_description(str(path))
        assert md.coSimulation.needsExecutionTool is False
        assert md.buildConfigurations[0].sourceFileSets[0].sourceFiles == ["fmu.c"]  # what fmpy compiles
        if shutil.which(native_build.MINGW):
            assert f"binaries/win64/{model}.dll" in names
        assert not any(n.startswith("resources/") for n in names), "a native FMU carries no Python"


@pytest.mark.integration
def test_native_fmus_have_the_pythonfmu_fmus_variables(native_fmus, fmu_dir):
    def described(path):
        md = read_model_description(str(path))
        return [
            (v.name, v.valueReference, v.type, v.causality, v.variability, v.initial, v.start, v.description)
            for v in md.modelVariables
        ], [(u.variable.name, [d.name for d in u.dependencies]) for u in md.outputs]

    for model, path in native_fmus.items():
        assert described(path) == described(fmu_dir / f"{model}.fmu"), model


@pytest.mark.integration
def test_both_kinds_give_every_real_a_unit_and_a_default_experiment(native_fmus, fmu_dir):
    for path in [*native_fmus.values(), *(fmu_dir / f"{m}.fmu" for m in native_fmus)]:
        md = read_model_description(str(path))
        defined = {u.name for u in md.unitDefinitions}
        reals = [v for v in md.modelVariables if v.type == "Real"]
        assert reals and all(v.unit in defined for v in reals), [
            v.name for v in reals if v.unit not in defined
        ]
        ex = md.defaultExperiment
        assert (ex.startTime, ex.stopTime, ex.stepSize) == ("0.0", "10.0", "0.001") or (
            float(ex.startTime), float(ex.stopTime), float(ex.stepSize)) == (0.0, 10.0, 0.001)  # fmt: skip


def test_units_come_from_the_descriptions():
    from pneucosim.fmus.wrappers import units

    assert units.unit_of("v", "body velocity [m/s]") == "m/s"
    assert units.unit_of("k", "ratio [-]") == "1"
    for bad in ("no unit here", "speed [furlong/fortnight]"):
        with pytest.raises(units.UnitError):
            units.unit_of("x", bad)


@pytest.mark.integration
def test_the_same_sources_build_the_same_fmu(native_fmus, tmp_path):
    again, _ = native_build.build_one("ProportionalValve", tmp_path)
    a, b = (zipfile.ZipFile(p) for p in (native_fmus["ProportionalValve"], again))
    for name in a.namelist():
        if not name.startswith("binaries/"):
            assert a.read(name) == b.read(name), name


class _Log:
    """An FMI logger that keeps ``(status, category, message)``."""

    def __init__(self):
        self.lines = []

    def __call__(self, env, name, status, category, message):
        self.lines.append((status, category.decode(), message.decode()))


def _instance(path: Path, tmp: Path, name: str, log: _Log):
    from fmpy.fmi2 import defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

    md = read_model_description(str(path))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path), str(tmp / name)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)  # fmt: skip
    cb = fmi2CallbackFunctions()
    log.keep = fmi2CallbackLoggerTYPE(log)  # alive as long as the logger
    cb.logger, cb.allocateMemory = log.keep, defaultCallbacks.allocateMemory
    cb.freeMemory = defaultCallbacks.freeMemory
    fmu.instantiate(loggingOn=True, callbacks=cb)
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    return fmu, {v.name: v.valueReference for v in md.modelVariables}


@pytest.mark.integration
@pytest.mark.parametrize(
    "name, value, said",
    [
        ("k1", -1.0, "ControllerGains.k1 = -1.0: must be > 0"),
        ("variant", "pid", "ControllerGains.variant = 'pid': must be one of 'proposed', 'passive'"),
        (
            "a3",
            500.0,
            "ControllerGains.a3 = 500.0: the observer (29) needs a1*a2 > a3 (Hurwitz A), a1*a2 = 200.0",
        ),
    ],
)
@pytest.mark.integration
def test_an_invalid_parameter_is_logged_as_invalid_parameter(native_fmus, tmp_path, name, value, said):
    log = _Log()
    fmu, vr = _instance(native_fmus["AdaptiveFuzzyController"], tmp_path, "c", log)
    (fmu.setString if isinstance(value, str) else fmu.setReal)([vr[name]], [value])
    with pytest.raises(Exception, match="fmi2ExitInitializationMode"):
        fmu.exitInitializationMode()
    fmu.freeInstance()
    assert "invalid_parameter" in {c for _, c, _ in log.lines}, log.lines
    assert any(said in m for _, _, m in log.lines), log.lines


@pytest.mark.integration
def test_a_non_finite_input_and_a_collapsed_bellow_are_logged_under_their_codes(native_fmus, tmp_path):
    log = _Log()
    fmu, vr = _instance(native_fmus["AdaptiveFuzzyController"], tmp_path, "c", log)
    fmu.exitInitializationMode()
    fmu.setReal([vr["z_s"]], [math.nan])
    assert fmu._functions["fmi2DoStep"](fmu.component, 0.0, 1e-3, 1) == 2  # fmi2Discard
    fmu.freeInstance()
    assert (3, "non_finite_input", "c: input z_s = nan is not finite at t = 0 s") in log.lines
    log = _Log()
    fmu, vr = _instance(native_fmus["PneumaticQuarterCar"], tmp_path, "p", log)
    fmu.setString([vr["pressure_init"]], ["absolute"])
    fmu.setReal([vr["P_init"]], [101325.0])  # an empty bellow
    fmu.exitInitializationMode()
    fmu.setReal([vr["z_r"]], [0.5])  # the road lifts the wheel into the body
    status = [fmu._functions["fmi2DoStep"](fmu.component, k * 1e-3, 1e-3, 1) for k in range(200)]
    fmu.freeInstance()
    assert 2 in status
    # the message of plant.check_state, from the sub-step's stage where the bellow collapsed
    said = (
        "p: bellow collapsed at t = 0.026125 s: L = -0.000355287 m <= 0 (z_s = 0.0586494 m, z_u = 0.239005 m)"
    )
    assert (3, "bellow_collapse", said) in log.lines, log.lines


@pytest.mark.integration
def test_the_controller_state_round_trips_through_bytes(native_fmus, tmp_path):
    path = native_fmus["AdaptiveFuzzyController"]
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path), str(tmp_path / "c")),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="c")  # fmt: skip
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    h, outs = 1e-3, [vr[n] for n in ("u", "xhat1", "thetaG_norm", "guard_active")]

    def run(k0, n):
        rows = []
        for k in range(k0, k0 + n):
            fmu.setReal([vr["z_s"]], [0.05 * math.exp(-k * h) * math.cos(7 * k * h)])
            fmu.doStep(k * h, h)
            rows.append(fmu.getReal(outs))
        return rows

    run(0, 100)
    data = fmu.serializeFMUstate(fmu.getFMUstate())
    first = run(100, 50)
    fmu.setFMUstate(fmu.deSerializeFMUstate(data))
    assert run(100, 50) == first
    fmu.terminate()
    fmu.freeInstance()


def _native_scenario(sc: Path, folder: Path) -> Path:
    text = sc.read_text()
    assert 'system = "paper-loop.ssd"' in text, sc
    path = folder / sc.name
    path.write_text(text.replace('system = "paper-loop.ssd"', f'system = "{NATIVE_SSD.as_posix()}"'))
    return path


@pytest.mark.integration
def test_every_shipped_scenario_is_byte_identical_on_native_fmus(tmp_path):
    """``pneucosim run`` of each shipped scenario with its system's FMUs swapped for the native ones: the
    results.csv recorded (on the pythonfmu FMUs, where the platform's libm is the recording's)."""
    want = same_bits.recorded()["results_csv_sha256"] if same_bits.platform_gap() is None else None
    moved = []
    for sc in same_bits.SHIPPED:
        out = tmp_path / sc.stem
        assert main(["run", str(_native_scenario(sc, tmp_path)), "--out", str(out), "--quiet"]) == 0
        if want is None:  # elsewhere: against the pythonfmu FMUs on this machine
            ref = tmp_path / f"{sc.stem}-pythonfmu"
            assert main(["run", str(sc), "--out", str(ref), "--quiet"]) == 0
            same = (out / "results.csv").read_bytes() == (ref / "results.csv").read_bytes()
        else:
            same = hashlib.sha256((out / "results.csv").read_bytes()).hexdigest() == want[sc.stem]
        if not same:
            moved.append(sc.stem)
    assert not moved
    assert len(same_bits.SHIPPED) >= 10


def _loop_config(sc, folder: Path, *, platform: str = "linux64") -> tuple[Path, list[str]]:
    """The loop_host configuration of ``sc``'s system on its (native) FMUs: paths, parameters, connections."""
    from pneucosim.orchestrator.studies import cosim

    system, mds, params = cosim.load_system(sc)
    lines = []
    vrs = {}
    for c in system.components:
        md = mds[c.name]
        vrs[c.name] = {v.name: (v.valueReference, v.type) for v in md.modelVariables}
        unzip = Path(extract(str(c.source), str(folder / c.name)))
        suffix = ".dll" if platform == "win64" else ".so"
        lib = unzip / "binaries" / platform / f"{md.coSimulation.modelIdentifier}{suffix}"
        lines.append(f"fmu {c.name} {lib} {md.guid} {(unzip / 'resources').as_uri()}")
    for comp, values in params.items():
        for k, v in values.items():
            vr, kind = vrs[comp][k]
            value = v if kind == "String" else (int(v) if kind == "Integer" else repr(float(v)))
            lines.append(f"{kind.lower()} {comp} {vr} {value}")
    for k in system.connections:
        lines.append(f"connect {k.src} {vrs[k.src][k.src_var][0]} {k.dst} {vrs[k.dst][k.dst_var][0]}")
    record = [r for r in sc.record]
    for r in record:
        comp, var = r.split(".", 1)
        lines.append(f"record {comp} {vrs[comp][var][0]}")
    lines.append(f"time {round(sc.start_time * 1e9)} {round(sc.step * 1e9)} {sc.n_steps}")
    path = folder / "loop.cfg"
    path.write_text("\n".join(lines) + "\n")
    return path, record


def _loop_scenario(tmp: Path):
    from pneucosim.orchestrator.engine import scenario

    sc = scenario.load(_native_scenario(ROOT / "scenarios" / "paper-sine.toml", tmp))
    return sc.with_changes(extrapolation="zoh", stop_time=2.0, output_interval=sc.step)


def _compare_with_the_master(sc, stdout: str, record: list[str], *, rel: float = 0.0):
    """The host's rows against ``pneucosim run`` of ``sc``: bit for bit, or within ``rel`` of each signal's
    largest magnitude."""
    import numpy as np
    from pneucosim.orchestrator.studies import cosim

    ours = cosim.simulate(sc).signals
    rows = [[float(v) for v in line.split(",")] for line in stdout.split()]
    assert len(rows) == sc.n_steps + 1
    for i, name in enumerate(["time", *record]):
        theirs = [r[i] for r in rows]
        if rel == 0.0:
            assert theirs == [float(x) for x in ours[name]], name
        else:
            scale = max(float(np.max(np.abs(ours[name]))), 1e-300)
            np.testing.assert_allclose(theirs, ours[name], rtol=0, atol=rel * scale, err_msg=name)


@pytest.mark.integration
@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
def test_a_c_host_without_python_runs_the_native_loop_bit_for_bit(tmp_path):
    """tests/c_host/loop_host.c, linked against nothing but the C library, steps the four native FMUs as the
    master does (Jacobi, zero-order hold): the same numbers as ``pneucosim run``, and no libpython in the
    process (its memory map is checked from inside)."""
    import subprocess

    host = tmp_path / "loop_host"
    src = ROOT / "tests" / "c_host" / "loop_host.c"
    subprocess.run(["cc", "-O1", "-std=c99", "-D_GNU_SOURCE", "-o", str(host), str(src), "-ldl"], check=True)
    sc = _loop_scenario(tmp_path)
    cfg, record = _loop_config(sc, tmp_path)
    env = {"PATH": "/usr/bin:/bin", "LD_LIBRARY_PATH": ""}  # nothing of Python in the environment
    proc = subprocess.run(
        ["ldd", str(host)], capture_output=True, text=True, check=True
    )  # the host links no Python
    assert "python" not in proc.stdout.lower()
    proc = subprocess.run([str(host), str(cfg)], capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr
    _compare_with_the_master(sc, proc.stdout, record)


def _wine() -> str | None:
    return shutil.which("wine64") or next(
        (p for p in ("/usr/lib/wine/wine64", "/usr/bin/wine") if Path(p).exists()), None
    )


@pytest.mark.integration
@pytest.mark.skipif(shutil.which(native_build.MINGW) is None, reason="no mingw-w64 (the win64 binaries)")
@pytest.mark.skipif(_wine() is None, reason="no Wine (Debian: wine64) to run the win64 binaries")
def test_the_win64_binaries_run_the_loop_under_wine(tmp_path):
    """The same loop host built with mingw-w64, run by Wine on the FMUs' win64 DLLs. Not the same bits: their
    sin, exp, erf are the Windows C runtime's (msvcrt), not glibc's. Measured over these 2 s: sin(pi) differs in
    its last bits at t = 0.5 s, the proposed controller's command from t = 0.108 s, and no signal by more than
    5e-12 of its largest value (docs/using-the-fmus.md); held here to 1e-9."""
    import os
    import subprocess

    host = tmp_path / "loop_host.exe"
    src = ROOT / "tests" / "c_host" / "loop_host.c"
    subprocess.run([native_build.MINGW, "-O1", "-std=c99", "-o", str(host), str(src)], check=True)
    sc = _loop_scenario(tmp_path)
    cfg, record = _loop_config(sc, tmp_path, platform="win64")
    text = cfg.read_text()
    for line in text.splitlines():  # Windows paths for Wine (Z: is /)
        if line.startswith("fmu "):
            parts = line.split()
            text = text.replace(parts[2], "Z:" + parts[2].replace("/", "\\"))
    cfg.write_text(text)
    env = {**os.environ, "WINEPREFIX": str(tmp_path / "wine"), "WINEDEBUG": "-all"}
    proc = subprocess.run(
        [_wine(), str(host), str(cfg)], capture_output=True, text=True, env=env, timeout=600
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    _compare_with_the_master(sc, proc.stdout, record, rel=1e-9)


@pytest.mark.integration
def test_export_fmu_is_one_valid_fmu_without_python_equal_to_the_master(tmp_path, capsys):
    """``pneucosim export-fmu``: a container of the native FMUs, valid, with no pythonfmu FMU inside, run by
    fmpy in a clean host (no pneucosim), equal to ``pneucosim run`` with zero-order hold and t0 + n*h."""
    from pneucosim.orchestrator.engine import scenario
    from pneucosim.orchestrator.studies import cosim

    from tests import clean_host

    paper = ROOT / "scenarios" / "paper-sine.toml"
    out = tmp_path / "loop.fmu"
    assert main(["export-fmu", str(paper), "--out", str(out)]) == 0
    assert "container holds its inputs" in capsys.readouterr().err
    assert validate_fmu(str(out)) == []
    inner = [n for n in zipfile.ZipFile(out).namelist() if n.startswith("resources/")]
    assert not any(n.endswith("slavemodule.txt") for n in inner), "a pythonfmu FMU is embedded"
    sc = scenario.load(paper)  # at its step, exported with it, a row a step
    sc = sc.with_changes(extrapolation="zoh", time_grid="products", stop_time=2.0, output_interval=sc.step)
    record = ["plant.z_s", "plant.zddot_s", "plant.P", "controller.u", "valve.mdot", "plant.RTF"]
    request = {"fmu": str(out), "step_ns": round(sc.step * 1e9), "steps": sc.n_steps, "outputs": record}
    theirs = clean_host.make("fmpy", ("fmpy", "numpy")).run("step", request, tmp_path)
    ours = cosim.simulate(sc).signals
    for name in record:
        assert theirs[name] == [float(x) for x in ours[name]], name


@pytest.mark.integration
def test_a_source_fmu_stripped_of_its_binaries_is_compiled_by_fmpy_to_the_same_numbers(native_fmus, tmp_path):
    """A platform without a shipped binary: fmpy, in a clean host with CMake, compiles the controller from its
    sources/ and steps it; the outputs are those of the shipped linux64 binary, bit for bit."""
    from tests import clean_host

    host = clean_host.make("fmpy-build", ("fmpy", "numpy", "cmake"))
    h, n = 1e-3, 300
    z = [0.05 * math.exp(-k * h) * math.cos(7 * k * h) for k in range(n)]
    outputs = ["u", "xhat1", "thetaG_norm", "guard_active_time"]
    request = {
        "fmu": str(native_fmus["AdaptiveFuzzyController"]),
        "step": h,
        "input": ["z_s", z],
        "outputs": outputs,
    }
    compiled = host.run("source_fmu", request, tmp_path)
    assert compiled["binaries"] == ["binaries/linux64/AdaptiveFuzzyController.so"]
    fmu, vr = _instance(native_fmus["AdaptiveFuzzyController"], tmp_path, "shipped", _Log())
    fmu.exitInitializationMode()
    shipped = []
    for k, value in enumerate(z):
        fmu.setReal([vr["z_s"]], [value])
        fmu.doStep(k * h, h)
        shipped.append(fmu.getReal([vr[o] for o in outputs]))
    fmu.freeInstance()
    assert compiled["outputs"] == shipped


@pytest.mark.integration
def test_the_exported_ssp_of_native_fmus_runs_in_libcosim_bit_for_bit(tmp_path):
    """libcosim in a clean host (no pneucosim, no Python in the FMUs) on ``export-ssp`` of the native system:
    ``pneucosim run``'s numbers with zero-order hold, every step."""
    from pneucosim.orchestrator.engine import scenario

    from tests import clean_host

    text = _native_scenario(ROOT / "scenarios" / "paper-sine.toml", tmp_path).read_text()
    path = tmp_path / "native-zoh.toml"
    assert "\ninterval = 1e-3\n" in text and "\nstep = 1.25e-4\n" in text
    text = text.replace('extrapolation = "linear"', 'extrapolation = "zoh"')
    # libcosim records every step: so does the run, at the shipped step
    text = text.replace("stop_time = 10.0", "stop_time = 3.0").replace(
        "\ninterval = 1e-3\n", "\ninterval = 1.25e-4\n"
    )
    path.write_text(text)
    out, ssp = tmp_path / "run", tmp_path / "native.ssp"
    assert main(["run", str(path), "--out", str(out), "--quiet"]) == 0
    assert main(["export-ssp", str(path), "--out", str(ssp)]) == 0
    sc = scenario.load(path)
    record = ["plant.z_s", "plant.P", "controller.u", "valve.mdot"]
    request = {"ssp": str(ssp), "instances": ["road", "plant", "controller", "valve"],
               "step_ns": round(sc.step * 1e9), "steps": sc.n_steps, "record": record}  # fmt: skip
    theirs = clean_host.make("libcosim", ("libcosimpy", "numpy")).run("libcosim", request, tmp_path)
    import csv

    with open(out / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    for name in record:
        assert theirs[name] == [float(r[name]) for r in rows], name


@pytest.mark.integration
def test_outputs_in_initialization_mode_are_the_pythonfmu_ones(native_fmus, fmu_dir, tmp_path):
    """Before fmi2ExitInitializationMode the outputs follow the parameters and inputs as set, on both kinds
    (OMSimulator reads them there: the native valve once gave NaN, an aliasing bug that -O2 exposed)."""
    for model in native_fmus:
        got = []
        for kind, path in (("native", native_fmus[model]), ("pythonfmu", fmu_dir / f"{model}.fmu")):
            md = read_model_description(str(path))
            fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path), str(tmp_path / f"{model}-{kind}")),
                            modelIdentifier=md.coSimulation.modelIdentifier, instanceName=kind)  # fmt: skip
            fmu.instantiate()
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
            outs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
            inputs = [v.valueReference for v in md.modelVariables if v.causality == "input"]
            fmu.setReal(inputs, [0.01 * (i + 1) + (2e5 if i == 5 else 0.0) for i in range(len(inputs))])
            got.append(fmu.getReal(outs))
            fmu.exitInitializationMode()
            got.append(fmu.getReal(outs))
            fmu.terminate()
            fmu.freeInstance()
        assert got[:2] == got[2:], model
        assert all(math.isfinite(v) for v in got[0]), model


@pytest.mark.integration
def test_each_fmus_page_is_written_for_a_tool_user(native_fmus, fmu_dir):
    """documentation/index.html of both kinds: the equations as maths, what the host needs, the recommended
    step and the direct feedthrough, the variables; no developer notes (docstrings, files of the checkout)."""
    import zipfile

    from pneucosim.fmus.wrappers import documentation

    for model in documentation.EQUATIONS:
        for kind, path in (("native", native_fmus[model]), ("pythonfmu", fmu_dir / f"{model}.fmu")):
            page = zipfile.ZipFile(path).read("documentation/index.html").decode()
            where = f"{kind} {model}"
            for section in ("<h2>Equations</h2>", "<h2>What the host must provide</h2>", "<h2>Stepping</h2>",
                            "Recommended communication step: 0.001 s", "<h2>Variables</h2>"):  # fmt: skip
                assert section in page, f"{where}: no {section!r}"
            assert documentation.EQUATIONS[model].strip()[:60] in page, where
            assert "MODEL.md" not in page and "<pre>" not in page, where  # no module docstrings
    page = zipfile.ZipFile(native_fmus["AdaptiveFuzzyController"]).read("documentation/index.html").decode()
    assert "Direct feedthrough" in page or "No output depends directly" in page


@pytest.mark.integration
@pytest.mark.skipif(shutil.which(native_build.MINGW) is None, reason="no mingw-w64 (the win64 kernels)")
@pytest.mark.skipif(_wine() is None, reason="no Wine (Debian: wine64) to run the win64 kernels")
def test_the_pythonfmu_fmus_bundle_win64_kernels_that_load_and_compute_under_wine(fmu_dir, tmp_path):
    """The win64 DLL each pythonfmu FMU with kernels bundles (where a 64-bit Windows CPython looks for it,
    checked against its record), loaded by a mingw-built host under Wine: every symbol the FMUs call is
    there, and the ISO road it computes is the Linux kernels' to 1e-12 (msvcrt's cos and sin, not glibc's)."""
    import json
    import subprocess

    from pneucosim.fmus.models import road
    from pneucosim.fmus.numerics import native

    fmu = zipfile.ZipFile(fmu_dir / "RoadProfile.fmu")
    names = [n for n in fmu.namelist() if f"/fmus/numerics/native/{native.WIN64_TAG}/" in n]
    dll = next(n for n in names if n.endswith(".dll"))
    assert dll.endswith(native.library_name("win64")) and f"{dll}.json" in names
    data, record = fmu.read(dll), json.loads(fmu.read(f"{dll}.json"))
    assert record["library"] == __import__("hashlib").sha256(data).hexdigest()
    (tmp_path / "kernels.dll").write_bytes(data)
    profile = road.Road(road.RoadParams(kind="iso8608", iso_class="C", n_harmonics=500))
    (tmp_path / "coefficients.bin").write_bytes(bytes(profile.iso_packed))
    host = tmp_path / "kernels_host.exe"
    src = ROOT / "tests" / "c_host" / "kernels_host.c"
    subprocess.run([native_build.MINGW, "-O1", "-std=c99", "-o", str(host), str(src)], check=True)
    env = {**__import__("os").environ, "WINEPREFIX": str(tmp_path / "wine"), "WINEDEBUG": "-all"}
    proc = subprocess.run([_wine(), str(host), "Z:" + str(tmp_path / "kernels.dll").replace("/", "\\"),
                           "Z:" + str(tmp_path / "coefficients.bin").replace("/", "\\"), "0", "0.0137", "200",
                           *native.SYMBOLS], capture_output=True, text=True, env=env, timeout=600)  # fmt: skip
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    rows = [list(map(float, line.split())) for line in proc.stdout.splitlines()]
    assert len(rows) == 200
    scale = max(abs(z) for _, z, _ in rows)
    for t, z, zdot in rows:
        here = profile(t)  # this platform's kernels
        assert abs(z - here[0]) <= 1e-12 * scale and abs(zdot - here[1]) <= 1e-12 * max(1.0, abs(here[1])), t
