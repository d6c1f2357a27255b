"""What the FMUs ship, run where pneucosim is not installed (``clean_host.py``): the four FMUs in one
interpreter in every load order and beside an FMU of another build, the exported SSP in libcosim, both
container FMUs and the controller alone under fmpy, and the paper loop on other CPython minors. Every
comparison with ``pneucosim run`` is bit for bit, from the first sample on."""

from __future__ import annotations

import csv
import itertools
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy.validation import validate_fmu
from pneucosim.fmus.wrappers import builder
from pneucosim.orchestrator.cli import main
from pneucosim.orchestrator.engine import scenario
from pneucosim.orchestrator.studies import cosim

from tests import clean_host, peers

pytestmark = pytest.mark.integration
ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "scenarios" / "paper-sine.toml"
BUILD = ROOT / "fmus" / "build"
MODELS = [s.model for s in builder.FMUS]
INSTANCE = {"RoadProfile": "road", "PneumaticQuarterCar": "plant", "AdaptiveFuzzyController": "controller"}
INSTANCE["ProportionalValve"] = "valve"
#: constant inputs that make every FMU move when stepped alone
INPUTS = {
    "plant": {"mdot": 0.001, "z_r": 0.01},
    "controller": {"z_s": 0.04},
    "valve": {"u": 3.0, "P": 5e5},
}
OUTPUTS = {
    "road": ["z_r", "zdot_r"],
    "plant": ["z_s", "zdot_s", "P", "zddot_s"],
    "controller": ["u", "xhat1", "xhat5", "ghat"],
    "valve": ["u_applied", "mdot"],
}


@pytest.fixture(scope="module")
def fmpy_host():
    return clean_host.make("fmpy", ("fmpy", "numpy"))


@pytest.fixture(scope="module")
def libcosim_host():
    return clean_host.make("libcosim", ("libcosimpy", "numpy"))


@pytest.fixture(scope="module")
def built():
    return builder.ensure_built()[0]


def _standalone(host, fmus: list[tuple[str, str]], tmp: Path) -> dict:
    request = {
        "fmus": fmus,
        "step": 1e-3,
        "steps": 20,
        "inputs": {name: INPUTS.get(name.split("#")[0], {}) for name, _ in fmus},
        "outputs": {name: OUTPUTS[name.split("#")[0]] for name, _ in fmus},
    }
    return host.run("standalone", request, tmp)


def test_the_four_fmus_load_together_in_every_order(fmpy_host, built, tmp_path):
    """Each order in a fresh clean interpreter (the first FMU imported is the one that could shadow the
    others); every FMU gives the same outputs as when it is alone in its process."""
    alone = {}
    for model in MODELS:
        alone.update(_standalone(fmpy_host, [(INSTANCE[model], str(built[model]))], tmp_path)["outputs"])
    packages = {builder.package_name(s, builder._digest(s)[:12]) for s in builder.FMUS}
    for order in itertools.permutations(MODELS):
        answer = _standalone(fmpy_host, [(INSTANCE[m], str(built[m])) for m in order], tmp_path)
        assert answer["outputs"] == alone, order
        assert set(answer["modules"]) == packages, order


def test_many_instances_of_each_fmu_live_in_one_process(fmpy_host, built, tmp_path):
    """As in a sweep worker: 25 instances of every FMU at once, each as good as a lone one."""
    fmus = [(f"{INSTANCE[m]}#{k}", str(built[m])) for m in MODELS for k in range(25)]
    answer = _standalone(fmpy_host, fmus, tmp_path)["outputs"]
    for m in MODELS:
        alone = _standalone(fmpy_host, [(INSTANCE[m], str(built[m]))], tmp_path)["outputs"][INSTANCE[m]]
        assert all(answer[f"{INSTANCE[m]}#{k}"] == alone for k in range(25)), m


def test_an_fmu_of_another_build_loads_beside_them(fmpy_host, built, tmp_path):
    """A plant built from a modified copy of the sources (gravity 9.80665 instead of 9.81) shares every
    module and class name with ours but its package: both run side by side, each with its own physics."""
    copy = tmp_path / "copy"
    for folder in ("fmus", "controller"):
        shutil.copytree(ROOT / folder, copy / "pneucosim" / folder, ignore=shutil.ignore_patterns("build"))
    plant = copy / "pneucosim" / "fmus" / "models" / "plant.py"
    text = plant.read_text()
    assert text.count("9.81") >= 1
    plant.write_text(text.replace("9.81", "9.80665"))
    other = tmp_path / "other"
    code = (
        f"import runpy, sys; sys.path.insert(0, {str(copy)!r}); import pneucosim.fmus.wrappers.builder as b; "
        f"assert b.__file__.startswith({str(copy)!r}), b.__file__; "
        "runpy.run_module('pneucosim.fmus.wrappers.builder', run_name='__main__')"
    )
    subprocess.run(
        [sys.executable, "-I", "-c", code, str(other), "PneumaticQuarterCar"], check=True, cwd=tmp_path
    )
    fmus = [(INSTANCE[m], str(built[m])) for m in MODELS]
    ours = _standalone(fmpy_host, fmus, tmp_path)["outputs"]
    both = _standalone(fmpy_host, [("plant#other", str(other / "PneumaticQuarterCar.fmu")), *fmus], tmp_path)
    assert len(set(both["modules"])) == len(MODELS) + 1
    assert {k: v for k, v in both["outputs"].items() if k != "plant#other"} == ours
    assert both["outputs"]["plant#other"] != ours["plant"]


def _results(folder: Path, names) -> dict:
    with open(folder / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    return {name: [float(r[name]) for r in rows] for name in names}


#: the step of the comparisons with other tools, which record at every step: the master's output interval
#: (paper-sine ships at 0.125 ms, recording every 1 ms)
STEP = 1e-3


def _zoh(sc: scenario.Scenario) -> scenario.Scenario:
    """The other tools exchange with zero-order hold (an SSP carries no extrapolation): so does the master
    they are compared with; the shipped files extrapolate linearly. At ``STEP``, a row a step."""
    assert sc.output_interval == STEP, sc.output_interval
    return sc.with_changes(extrapolation="zoh", step=STEP)


@pytest.fixture(scope="module")
def paper_zoh(tmp_path_factory) -> Path:
    """scenarios/paper-sine.toml with zero-order hold at ``STEP``, as a file (for the command line)."""
    text = PAPER.read_text().replace(
        'system = "paper-loop.ssd"', f'system = "{PAPER.parent / "paper-loop.ssd"}"'
    )
    assert 'extrapolation = "linear"' in text and "\nstep = 1.25e-4\n" in text
    text = text.replace('extrapolation = "linear"', 'extrapolation = "zoh"')
    path = tmp_path_factory.mktemp("zoh") / "paper-sine-zoh.toml"
    path.write_text(text.replace("\nstep = 1.25e-4\n", f"\nstep = {STEP!r}\n"))
    return path


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    """``pneucosim run scenarios/paper-sine.toml``: the results every interpreter must reproduce."""
    out = tmp_path_factory.mktemp("paper") / "run"
    assert main(["run", str(PAPER), "--out", str(out), "--quiet"]) == 0
    return out


def test_exported_ssp_in_libcosim_equals_pneucosim_run(libcosim_host, paper_zoh, tmp_path):
    out = tmp_path / "run"
    assert main(["run", str(paper_zoh), "--out", str(out), "--quiet"]) == 0
    ssp = tmp_path / "paper.ssp"
    assert main(["export-ssp", str(paper_zoh), "--out", str(ssp)]) == 0
    sc = scenario.load(paper_zoh)
    record = ["plant.z_s", "plant.P", "controller.u", "valve.mdot"]
    request = {
        "ssp": str(ssp),
        "instances": list(INSTANCE.values()),
        "step_ns": round(sc.step * 1e9),
        "steps": sc.n_steps,
        "record": record,
    }
    theirs = libcosim_host.run("libcosim", request, tmp_path)
    ours = _results(out, record)
    for name in record:
        assert theirs[name] == ours[name], name


def test_libcosim_through_its_api_equals_the_master(libcosim_host, tmp_path):
    """libcosim given the FMUs, connections and parameters one by one through its C API."""
    sc = _zoh(scenario.load(PAPER)).with_changes(stop_time=2.0)
    system, mds, params = cosim.load_system(sc)
    theirs = libcosim_host.run("libcosim", peers.libcosim_request(sc, system, params), tmp_path)
    ours = cosim.simulate(sc).signals
    for name in sc.record:
        assert theirs[name] == [float(x) for x in ours[name]], name


CONTAINER_RECORD = ["plant.z_s", "plant.zddot_s", "plant.P", "controller.u", "valve.mdot", "plant.RTF"]


def _container_equals_master(host, sc, fmu: Path, tmp: Path):
    assert validate_fmu(str(fmu)) == []
    request = {
        "fmu": str(fmu),
        "step_ns": round(sc.step * 1e9),
        "steps": sc.n_steps,
        "outputs": CONTAINER_RECORD,
    }
    theirs = host.run("step", request, tmp)
    ours = cosim.simulate(sc).signals
    for name in CONTAINER_RECORD:
        assert theirs[name] == [float(x) for x in ours[name]], name


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_toolbox_container_under_fmpy_equals_the_master(fmpy_host, tmp_path, algorithm):
    # the toolbox's container passes its embedded FMUs t_n = t0 + n*h and steps of h
    sc = _zoh(scenario.load(PAPER)).with_changes(stop_time=2.0, algorithm=algorithm, time_grid="products")
    system, _, _ = cosim.load_system(sc)
    fmu = peers.toolbox_container(
        system, CONTAINER_RECORD, sc.step, tmp_path / "container.fmu", sequential=algorithm == "gauss-seidel"
    )
    _container_equals_master(fmpy_host, sc, fmu, tmp_path)


def test_fmpy_container_under_fmpy_equals_the_master_in_its_exchange_order(fmpy_host, tmp_path):
    """fmpy's Rust container steps every FMU (Jacobi), then passes connections one by one in their order, so a
    feedthrough output already sees the inputs set before it; before the first step it passes them once.
    The master does the same with exchange = "connection-order" and initial_exchange = "single-pass"."""
    sc = _zoh(scenario.load(PAPER)).with_changes(
        stop_time=2.0, initial_exchange="single-pass", exchange="connection-order", time_grid="products"
    )
    system, mds, _ = cosim.load_system(sc)
    fmu = peers.fmpy_container(system, mds, CONTAINER_RECORD, sc.step, tmp_path / "container.fmu")
    _container_equals_master(fmpy_host, sc, fmu, tmp_path)


def test_controller_alone_from_a_recorded_csv_reproduces_the_closed_loop(fmpy_host, built, tmp_path):
    sc = _zoh(scenario.load(PAPER)).with_changes(stop_time=2.0)  # the controller saw z_s as sampled
    run = cosim.simulate(sc).signals
    measurement = tmp_path / "measurement.csv"
    with open(measurement, "w") as f:
        f.write('"time","z_s"\n')
        for t, z in zip(run["time"], run["plant.z_s"]):
            f.write(f"{float(t)!r},{float(z)!r}\n")
    request = {
        "fmu": str(built["AdaptiveFuzzyController"]),
        "stop_time": sc.stop_time,
        "step": sc.step,
        "outputs": ["u"],
        "input": str(measurement),
    }
    theirs = fmpy_host.run("simulate", request, tmp_path)
    # simulate_fmu steps at t = n*h (9*0.001 = 0.009000000000000001, not the master's 0.009) and interpolates
    # the CSV linearly there: the controller sees its input and time off by an ulp, so: equal to rounding
    u = np.asarray([float(x) for x in run["controller.u"]])
    np.testing.assert_allclose(theirs["u"], u, rtol=0, atol=1e-9 * np.max(np.abs(u)))


@pytest.mark.parametrize("version", ["3.12", "3.13"])
def test_paper_loop_is_bit_identical_on_other_cpython_minors(version, paper_run, tmp_path):
    """``pip install .`` under another CPython minor, then ``pneucosim run`` of the paper scenario: the same
    ``results.csv``, byte for byte, as this interpreter's. The command is the installed launcher, as a user
    types it (the wheel carries it as a script beside the console script ``pneucosim-cli``)."""
    python = clean_host.interpreter(version)
    if python is None:
        pytest.skip(f"no CPython {version} on this machine")
    if sys.version_info[:2] == tuple(map(int, version.split("."))):
        pytest.skip("the same minor as this interpreter")
    packages = ("numpy", "scipy", "fmpy", "pythonfmu", "matplotlib", "dask[distributed]")
    host = clean_host.make(f"project{version}", packages, python=python, project=True)
    out = tmp_path / "run"
    proc = host.command_run("pneucosim", ["run", str(PAPER), "--out", str(out), "--quiet"], cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert (out / "results.csv").read_bytes() == (paper_run / "results.csv").read_bytes()


def test_every_fmu_validates_with_no_problem(built):
    for model, path in built.items():
        assert validate_fmu(str(path)) == [], model


def test_what_the_fmus_ship_compiles_under_the_oldest_cpython_they_claim(built, tmp_path):
    """The FMUs' binaries use the stable ABI from CPython 3.8 on; so must their Python code."""
    python = clean_host.interpreter("3.8")
    if python is None:
        pytest.skip("no CPython 3.8 on this machine")
    sources = []
    for model, path in built.items():
        with zipfile.ZipFile(path) as zf:
            for name in zf.namelist():
                if name.endswith(".py"):
                    sources.append(Path(zf.extract(name, tmp_path / model)))
    proc = subprocess.run(
        [str(python), "-I", "-m", "py_compile", *map(str, sources)], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr
    assert len(sources) > 4 * 8


def test_the_fmus_exit_cleanly_under_python_dev_mode(fmpy_host, built, tmp_path):
    """Many instances of each FMU in one process, under ``python -X dev`` (debug allocator hooks), then the
    interpreter's normal shutdown: every process exits 0 with nothing on stderr, and each slave module's
    namespace keeps at least as many references as it has holders (an under-count is freed while live at
    exit: glibc's "corrupted double-linked list"). benchmarks/exit_soak.py runs the 100-process version."""
    import json

    from tests.clean_host import SCRIPT

    request = tmp_path / "request.json"
    request.write_text(json.dumps({"fmus": [[m, str(p)] for m, p in built.items()], "n": 6}))
    for i in range(8):
        result = tmp_path / f"result{i}.json"
        proc = fmpy_host.python_run(
            ["-X", "dev", str(SCRIPT), "instances", str(request), str(result)], cwd=tmp_path
        )
        assert proc.returncode == 0 and not proc.stderr.strip(), (i, proc.returncode, proc.stderr[-2000:])
        counts = json.loads(result.read_text())
        assert set(counts) and {k.rsplit("_", 1)[0] for k in counts} == set(built), counts
        assert all(refs >= holders for refs, holders in counts.values()), counts


def _invalid_accesses_in(log: str, where: str) -> list[str]:
    """valgrind's error records of ``log`` ("Invalid read/write/free ...") with a frame in ``where``."""
    records, current = [], []
    for line in log.splitlines():
        body = line.split("== ", 1)[-1] if line.startswith("==") else line
        if not body.strip():
            if current:
                records.append("\n".join(current))
            current = []
        else:
            current.append(body)
    records.append("\n".join(current))
    return [r for r in records if r.startswith("Invalid") and where in r]


@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind is not installed")
def test_no_fmu_binary_touches_freed_memory_at_a_python_host_s_exit(fmpy_host, built, tmp_path):
    """The deterministic form of the test above: a Python host that extracts each instance anew (fmpy's
    ``extract``) loads a copy of pythonfmu's binary per instance, and each copy's library destructor used to
    reset a global the exit handlers had destroyed (valgrind: an invalid read in
    ``finalizePythonInterpreter``; now and then glibc's abort). The FMUs now release that state from
    Python's ``atexit`` (fmus/wrappers/pythonfmu_exit.py): no error record of valgrind has a frame in an FMU
    binary."""
    import json

    from tests.clean_host import SCRIPT

    two = {m: built[m] for m in ("RoadProfile", "ProportionalValve")}  # the two that start fastest
    request = tmp_path / "request.json"
    request.write_text(json.dumps({"fmus": [[m, str(p)] for m, p in two.items()], "n": 2}))
    proc = fmpy_host.command_run(
        shutil.which("valgrind"),
        ["--error-limit=no", str(fmpy_host.python), "-I", str(SCRIPT), "instances", str(request), "r.json"],
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "ERROR SUMMARY" in proc.stderr, proc.stderr[-3000:]  # valgrind ran and reported
    assert json.loads((tmp_path / "r.json").read_text()), "the job ran no instance"
    assert _invalid_accesses_in(proc.stderr, "/binaries/linux64/") == []
