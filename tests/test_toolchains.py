"""The FMUs in tool chains nobody here wrote: an SSP archive run by libcosim, a container FMU made by
fmu-manipulation-toolbox (Jacobi and Gauss-Seidel), the controller FMU driven alone by a recorded CSV in
fmpy.simulate_fmu, and a C host that loads the controller through the FMI 2.0 C API."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.ssp.ssd import read_ssd

from orchestrator import cosim, peers, scenario
from orchestrator.cli import main

pytestmark = pytest.mark.integration
ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "scenarios" / "paper-sine.toml"


def _close(ours, theirs, names, rel=1e-9):
    for name in names:
        scale = max(np.max(np.abs(ours[name])), 1e-300)
        np.testing.assert_allclose(
            theirs[name], ours[name][: len(theirs[name])], rtol=0, atol=rel * scale, err_msg=name
        )


def test_export_ssp_is_standard_and_libcosim_runs_it(tmp_path):
    ssp = tmp_path / "paper.ssp"
    assert main(["export-ssp", str(PAPER), "--out", str(ssp)]) == 0
    ssd = read_ssd(str(ssp), validate=True)
    assert [e.name for e in ssd.system.elements] == ["road", "plant", "controller", "valve"]
    with zipfile.ZipFile(ssp) as zf:
        assert {"resources/PneumaticQuarterCar.fmu", "resources/AdaptiveFuzzyController.fmu"} <= set(
            zf.namelist()
        )
    sc = scenario.load(PAPER)
    system, mds, params = cosim.load_system(sc)
    theirs = peers.run_libcosim_ssp(ssp, sc, mds)
    ours = cosim.simulate(sc).signals
    _close(ours, theirs, sc.record)


CONTAINER_RECORD = ["plant.z_s", "plant.zddot_s", "plant.P", "controller.u", "valve.mdot", "plant.RTF"]


def _container_agrees(sc, make_container):
    """Run the container FMU ``make_container(system, mds)`` builds under fmpy.simulate_fmu and compare it with
    the master on the same scenario."""
    system, mds, params = cosim.load_system(sc)
    fmu = make_container(system, mds)
    theirs = simulate_fmu(
        str(fmu), stop_time=sc.stop_time, step_size=sc.step, output_interval=sc.step, output=CONTAINER_RECORD
    )
    ours = cosim.simulate(sc).signals
    assert len(theirs) == len(ours["time"])
    _close(ours, theirs, CONTAINER_RECORD)


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_toolbox_container_agrees_with_the_master(tmp_path, algorithm):
    sc = scenario.load(PAPER).with_changes(stop_time=2.0, algorithm=algorithm)
    _container_agrees(
        sc,
        lambda system, mds: peers.toolbox_container(
            system,
            CONTAINER_RECORD,
            sc.step,
            tmp_path / "container.fmu",
            sequential=algorithm == "gauss-seidel",
        ),
    )


def test_fmpy_container_agrees_with_the_master_in_its_exchange_order(tmp_path):
    """fmpy's Rust container steps every FMU (Jacobi), then passes connections one by one in their order, so a
    feedthrough output already sees the inputs set before it; before the first step it passes them once.
    The master does the same with exchange = "connection-order" and initial_exchange = "single-pass"."""
    sc = scenario.load(PAPER).with_changes(
        stop_time=2.0, initial_exchange="single-pass", exchange="connection-order"
    )
    _container_agrees(
        sc,
        lambda system, mds: peers.fmpy_container(
            system, mds, CONTAINER_RECORD, sc.step, tmp_path / "container.fmu"
        ),
    )


def test_controller_alone_from_recorded_csv_reproduces_the_closed_loop_command(tmp_path):
    sc = scenario.load(PAPER).with_changes(stop_time=2.0)
    run = cosim.simulate(sc, out_dir=tmp_path / "loop").signals
    csv = tmp_path / "measurement.csv"
    with open(csv, "w") as f:
        f.write('"time","z_s"\n')
        for t, z in zip(run["time"], run["plant.z_s"]):
            f.write(f"{float(t)!r},{float(z)!r}\n")
    from fmpy.util import read_csv

    result = simulate_fmu(
        str(ROOT / "fmus" / "build" / "AdaptiveFuzzyController.fmu"),
        stop_time=sc.stop_time,
        step_size=sc.step,
        output_interval=sc.step,
        input=read_csv(csv),
        output=["u"],
    )
    np.testing.assert_allclose(
        result["u"], run["controller.u"], rtol=0, atol=1e-9 * np.max(np.abs(run["controller.u"]))
    )


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
def test_c_host_steps_the_controller_through_the_fmi_c_api(tmp_path):
    host = tmp_path / "host"
    subprocess.run(
        ["cc", "-O1", "-o", str(host), str(ROOT / "tests" / "c_host" / "host.c"), "-ldl"], check=True
    )
    fmu = ROOT / "fmus" / "build" / "AdaptiveFuzzyController.fmu"
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzip = Path(extract(str(fmu), str(tmp_path / "fmu")))
    lib = unzip / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    libpython = Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("LDLIBRARY")
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
    env["LD_PRELOAD"] = str(libpython)
    env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p.endswith("site-packages") or p == str(ROOT))
    env["PYTHONHOME"] = sys.base_prefix
    h, n = 1e-3, 500
    z = [float(0.05 * np.exp(-k * h) * np.cos(7 * k * h)) for k in range(n)]
    proc = subprocess.run(
        [str(host), str(lib), (unzip / "resources").as_uri(), md.guid, str(vr["z_s"]), str(vr["u"]), repr(h)],
        input="\n".join(map(repr, z)),
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    u_host = np.array([float(v) for v in proc.stdout.split()])
    import controller as ctl

    g = ctl.ControllerGains()
    s = ctl.init(g, (z[0], 0, 0, 0, 0), 0.0)
    expected = []
    for k in range(n):
        u, s = ctl.step(s, (z[k], 0, 0, 0, 0), k * h, h, g)
        expected.append(u)
    np.testing.assert_allclose(u_host, expected, rtol=1e-12, atol=1e-12 * np.max(np.abs(expected)))
