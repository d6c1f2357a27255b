"""The FMUs in tool chains nobody here wrote, beyond those run in clean Python hosts (``test_clean_host.py``):
the exported SSP read by fmpy's schema-validating reader, and a C host that loads the controller through the
FMI 2.0 C API with nothing but the CPython runtime (no site-packages, no checkout)."""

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
from fmpy import extract, read_model_description
from fmpy.ssp.ssd import read_ssd
from pneucosim.orchestrator.cli import main

pytestmark = pytest.mark.integration
ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "scenarios" / "paper-sine.toml"


def _close(ours, theirs, names, rel=1e-9):
    for name in names:
        scale = max(np.max(np.abs(ours[name])), 1e-300)
        np.testing.assert_allclose(
            theirs[name], ours[name][: len(theirs[name])], rtol=0, atol=rel * scale, err_msg=name
        )


def test_export_ssp_is_standard_and_carries_every_tool_s_master(tmp_path, capsys):
    ssp = tmp_path / "paper.ssp"
    assert main(["export-ssp", str(PAPER), "--out", str(ssp)]) == 0
    # the scenario's linear extrapolation is the master's, and the command says the archive runs without it
    assert "note: master.extrapolation = 'linear' stays pneucosim's" in capsys.readouterr().err
    ssd = read_ssd(str(ssp), validate=True)
    assert [e.name for e in ssd.system.elements] == ["road", "plant", "controller", "valve"]
    with zipfile.ZipFile(ssp) as zf:
        assert {"resources/PneumaticQuarterCar.fmu", "resources/AdaptiveFuzzyController.fmu"} <= set(
            zf.namelist()
        )
        text = zf.read("SystemStructure.ssd").decode()
    # libcosim's step size, OMSimulator's master (first annotation of the system), both the scenario's step
    # (0.125 ms), and no ssv:String binding: the paper scenario's strings are the FMUs' defaults, and
    # OMSimulator would drop them
    assert 'osp:FixedStepAlgorithm baseStepSize="0.000125"' in text
    system_annotations = text.split("</ssd:Connections>")[1].split("</ssd:System>")[0]
    assert system_annotations.split("<ssc:Annotation ")[1].startswith('type="org.openmodelica"')
    assert 'oms:FixedStepMaster description="oms-ma" stepSize="0.000125"' in system_annotations
    assert "ssv:String" not in text


def test_export_ssp_binds_a_non_default_string_and_says_omsimulator_drops_it(tmp_path, capsys):
    ssp = tmp_path / "bump.ssp"
    assert main(["export-ssp", str(ROOT / "scenarios" / "bump-20kmh.toml"), "--out", str(ssp)]) == 0
    err = capsys.readouterr().err
    assert "road.kind" in err and "bound as ssv:String, which OMSimulator" in err
    read_ssd(str(ssp), validate=True)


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
    # the base interpreter, not the project's venv: no pneucosim, no checkout; and a numpy that cannot be
    # imported, first on the path: the controller FMU needs nothing but the standard library
    blocker = tmp_path / "blocker" / "numpy"
    blocker.mkdir(parents=True)
    (blocker / "__init__.py").write_text("raise ImportError('the controller FMU must not import numpy')\n")
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON") and k != "VIRTUAL_ENV"}
    env["LD_PRELOAD"] = str(libpython)
    env["PYTHONHOME"] = sys.base_prefix
    env["PYTHONPATH"] = str(blocker.parent)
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
    from pneucosim import controller as ctl

    g = ctl.ControllerGains()
    s = ctl.init(g, (z[0], 0, 0, 0, 0), 0.0)
    expected = []
    for k in range(n):
        u, s = ctl.step(s, (z[k], 0, 0, 0, 0), k * h, h, g)
        expected.append(u)
    np.testing.assert_allclose(u_host, expected, rtol=1e-12, atol=1e-12 * np.max(np.abs(expected)))
