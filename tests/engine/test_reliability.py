"""Reliability: injected faults stop a run loudly and keep its results; physical faults are named events;
untrusted archives are refused before loading; long runs keep memory flat."""

from __future__ import annotations

import json
import subprocess
import sys
import tracemalloc
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy.util import read_csv
from pneucosim.fmus.wrappers.builder import build_script
from pneucosim.orchestrator.cli import main
from pneucosim.orchestrator.engine import scenario
from pneucosim.orchestrator.engine.errors import FmuRefused
from pneucosim.orchestrator.engine.fmi import FmuSlave, check_archive
from pneucosim.orchestrator.studies import cosim

from tests.fault_system import SSD

pytestmark = pytest.mark.integration
ROOT = Path(__file__).resolve().parents[2]
BUILD = ROOT / "fmus" / "build"


@pytest.fixture(scope="module")
def fault_fmus(tmp_path_factory):
    out = tmp_path_factory.mktemp("faults")
    return {
        name: build_script(
            ROOT / "tests" / "fault_fmus" / f"{script}.py", out / f"{name}.fmu", needsExecutionTool=False
        )
        for name, script in (
            ("FaultInjector", "fault_injector_fmu"),
            ("BrokenInstantiate", "broken_instantiate_fmu"),
        )
    }


def _scenario(tmp_path, fault_fmu, mode, *, timeout=0.0, stop=0.2):
    (tmp_path / "faults.ssd").write_text(SSD.format(build=BUILD.as_posix(), fault=Path(fault_fmu).as_posix()))
    path = tmp_path / "fault.toml"
    params = f'[parameters.fault]\nmode = "{mode}"\nat = 0.05\n' if "FaultInjector" in str(fault_fmu) else ""
    path.write_text(f"""system = "faults.ssd"
[experiment]
stop_time = {stop}
[master]
step = 1e-3
step_timeout = {timeout}
[output]
variables = ["plant.z_s", "plant.P", "fault.mdot"]
{params}""")
    return path


@pytest.mark.parametrize(
    "mode, call, status",
    [
        ("raise", "fmi2DoStep", "fmi2Fatal"),
        ("discard", "fmi2DoStep", "fmi2Discard"),
        ("nan", "fmi2GetReal", "non-finite output mdot = nan"),
        ("hang", "fmi2DoStep", "timeout"),
    ],
)
def test_injected_fault_stops_the_run_names_it_and_keeps_results(tmp_path, fault_fmus, mode, call, status):
    sc = _scenario(tmp_path, fault_fmus["FaultInjector"], mode, timeout=0.5 if mode == "hang" else 0.0)
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "pneucosim.orchestrator.cli", "run", str(sc), "--out", str(out), "--quiet"],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    assert f"fault: {call} returned {status}" in proc.stderr
    assert "at t = 0.05" in proc.stderr
    if mode == "discard":
        assert "injected discard" in proc.stderr  # the FMU's own log text
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["run"]["complete"] is False and call in meta["run"]["error"]
    # the fault as a typed event: the FMI call and status, the instance, and its code where one is known
    fault = meta["events"][-1]
    expected = {"nan": "non_finite_output", "hang": "step_timeout"}.get(mode, "fmu_failure")
    assert fault["event"] == expected and fault["call"] == call and fault["instance"] == "fault"
    assert fault.get("variable") == ("mdot" if mode == "nan" else None)
    res = read_csv(out / "results.csv")
    assert 40 <= len(res) <= 52 and np.all(np.isfinite(res["plant.P"]))


def test_instantiation_failure_is_named_and_frees_the_others(tmp_path, fault_fmus):
    sc = scenario.load(_scenario(tmp_path, fault_fmus["BrokenInstantiate"], "none"))
    result = cosim.simulate(sc, out_dir=tmp_path / "out")
    assert not result.complete and "fault: fmi2Instantiate returned failed" in result.error
    run = json.loads((tmp_path / "out" / "metadata.json").read_text())["run"]
    assert run["status"] == "failed" and "fmi2Instantiate" in run["error"]
    assert FmuSlave.live == []
    assert main(["run", str(sc.path), "--out", str(tmp_path / "o2"), "--quiet"]) == 1


def test_physical_faults_and_controller_events_are_named(tmp_path):
    sc = scenario.load(ROOT / "scenarios" / "paper-sine.toml").with_changes(stop_time=1.0)
    result = cosim.simulate(sc, out_dir=tmp_path / "ok")
    names = [e["event"] for e in result.metadata["events"]]
    assert "thetaG_guard_active" in names  # measured: the guard is active from the first sub-steps
    guard = next(e for e in result.metadata["events"] if e["event"] == "thetaG_guard_active")
    assert guard["count"] == int(result.signals["controller.guard_active"][-1]) > 0
    collapse = sc.with_changes(
        parameters={
            "plant": {
                "z_s_init": -0.17,
                "zdot_s_init": -3.0,
                "pressure_init": "absolute",
                "P_init": 101325.0,
            },
            "controller": {"variant": "passive"},
        }
    )
    result = cosim.simulate(collapse, out_dir=tmp_path / "collapse")
    assert result.metadata["events"][-1]["event"] == "bellow_collapse"
    # the plant's own code for the fault (its FMI log category), with the call and status that carried it:
    # Back-CFC at 1 ms with every input extrapolated, the command too, exhausts the bellow (docs/results.md)
    cfc = sc.with_changes(
        parameters={"controller": {"variant": "back_cfc"}},
        stop_time=3.0,
        step=1e-3,
        extrapolate={"valve.u": "linear"},
    )
    fault = cosim.simulate(cfc).metadata["events"][-1]
    assert fault["event"] == "pressure_out_of_range" and fault["instance"] == "plant"
    assert fault["call"] == "fmi2DoStep" and fault["status"] == "fmi2Discard" and 2.5 < fault["time"] < 2.7
    sink = sc.with_changes(
        parameters={"valve": {"q_as": 5.0, "dP_fade": 1e-3}, "controller": {"variant": "passive"}},
        stop_time=0.5,
    )
    assert cosim.simulate(sink).complete  # a valve that is shut never empties the bellow


def _zip(path: Path, entries: dict) -> Path:
    with zipfile.ZipFile(path, "w") as zf:
        for name, data in entries.items():
            zf.writestr(name, data)
    return path


def test_untrusted_archives_are_refused_before_loading(tmp_path, capsys):
    good = zipfile.ZipFile(BUILD / "ProportionalValve.fmu")
    md = good.read("modelDescription.xml")
    cases = {
        "dotdot.fmu": ({"modelDescription.xml": md, "../evil.py": b"x"}, "escapes the extraction folder"),
        "absolute.fmu": ({"modelDescription.xml": md, "/tmp/evil.py": b"x"}, "escapes the extraction folder"),
        "nobinary.fmu": ({"modelDescription.xml": md}, "no binary binaries/linux64/ProportionalValve.so"),
        "fmi3.fmu": (
            {"modelDescription.xml": md.replace(b'fmiVersion="2.0"', b'fmiVersion="3.0"')},
            "only FMI 2.0 is supported",
        ),
        "me.fmu": (
            {
                "modelDescription.xml": md.replace(b"<CoSimulation", b"<ModelExchange").replace(
                    b"</CoSimulation", b"</ModelExchange"
                )
            },
            "not a Co-Simulation FMU",
        ),
        "nomd.fmu": ({"resources/x": b"x"}, "no modelDescription.xml"),
    }
    for name, (entries, fragment) in cases.items():
        with pytest.raises(FmuRefused, match=fragment):
            check_archive(_zip(tmp_path / name, entries))
    (tmp_path / "text.fmu").write_text("not a zip")
    with pytest.raises(FmuRefused, match="not a zip archive"):
        check_archive(tmp_path / "text.fmu")
    assert not (tmp_path / "evil.py").exists()
    # through the command line: exit 2 with the message, nothing extracted
    ssd = (
        (ROOT / "scenarios" / "paper-loop.ssd")
        .read_text()
        .replace("../fmus/build/ProportionalValve.fmu", (tmp_path / "dotdot.fmu").as_posix())
        .replace("../fmus/build/", BUILD.as_posix() + "/")
    )
    (tmp_path / "loop.ssd").write_text(ssd)
    (tmp_path / "s.toml").write_text('system = "loop.ssd"\n')
    assert main(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    assert "escapes the extraction folder" in capsys.readouterr().err


@pytest.mark.slow
def test_memory_does_not_grow_with_simulated_time(tmp_path):
    """A long run streams its results: Python memory allocated during the stepping loop stays flat when the
    simulated time grows fourfold (ISO 8608 road, passive, 1 s output interval; the 1000 s version is
    benchmarks/bench_long_run.py --stepping). 5 s against 20 s: tracemalloc slows the loop about fourfold."""
    base = scenario.load(ROOT / "scenarios" / "iso8608-b-60kmh.toml").with_changes(
        output_interval=1.0,
        parameters={
            "controller": {"variant": "passive"},
            "road": {"kind": "iso8608", "iso_class": "B", "speed": 16.666666666666668},
            "plant": {"dm_s": 0.0},
        },
    )
    peaks = []
    for stop in (5.0, 20.0):
        cosim.simulate(base.with_changes(stop_time=stop), out_dir=tmp_path / "warm")
        tracemalloc.start()
        cosim.simulate(base.with_changes(stop_time=stop), out_dir=tmp_path / f"run{stop}")
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
    assert peaks[1] < peaks[0] * 1.2 + 1e6, peaks


def _vm_size_mib() -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmSize:"):
            return int(line.split()[1]) // 1024
    raise AssertionError("no VmSize in /proc/self/status")


@pytest.mark.skipif(not Path("/proc/self/status").is_file(), reason="reads /proc/self/status (Linux)")
def test_a_freed_pythonfmu_instance_leaves_no_interpreter_state_behind():
    """pythonfmu's binary keeps its interpreter state, and the worker thread that state joins, until the
    state is released: left to the exit, it is released twice there (the abort at exit of
    engine/pythonfmu_state.py), and until then each instance keeps its worker's 8 MiB stack mapped. Freed
    with its instance, ten instances add about the size of their ten copies of the binary (3 MiB here);
    without it, 83 MiB, a stack per instance."""
    road = BUILD / "RoadProfile.fmu"
    FmuSlave(road, "road").close()  # the first: the libraries it needs, Python modules, the stack cache
    before = _vm_size_mib()
    for i in range(10):
        FmuSlave(road, f"road{i}").close()
    assert _vm_size_mib() - before < 40  # a stack per instance would be 80
