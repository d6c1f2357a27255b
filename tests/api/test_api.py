"""The Python API (``import pneucosim``): what docs/python-api.md promises, and that the command line is a
thin layer over it (the same folder, byte for byte)."""

from __future__ import annotations

import inspect
import subprocess
import sys
from pathlib import Path

import numpy as np
import pneucosim
import pytest

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "scenarios" / "paper-sine.toml"


def test_importing_the_package_loads_nothing_heavy():
    code = "import sys, pneucosim; print(sorted(m for m in ('numpy', 'fmpy', 'scipy', 'matplotlib') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_version_is_the_distributions():
    from importlib.metadata import version

    assert pneucosim.__version__ == version("pneucosim")
    out = subprocess.run([str(Path(sys.executable).parent / "pneucosim"), "--version"], capture_output=True,
                         text=True, check=True).stdout  # fmt: skip
    assert out.strip() == f"pneucosim {pneucosim.__version__}"


def test_every_public_name_resolves_and_is_documented():
    assert "pneucosim.run(" in pneucosim.__doc__
    for name in pneucosim.__all__:
        obj = getattr(pneucosim, name)
        if callable(obj) and not isinstance(obj, type):
            doc = inspect.getdoc(obj) or ""
            assert "Parameters\n----------" in doc and "Returns\n-------" in doc, name
            assert inspect.signature(obj).return_annotation is not inspect.Signature.empty, name
    assert set(pneucosim.__all__) <= set(dir(pneucosim))
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        pneucosim.nope  # noqa: B018


def test_load_applies_changes_validated_and_merges_parameters():
    sc = pneucosim.load(PAPER, stop_time=0.5, parameters={"controller": {"variant": "passive"}})
    assert sc.stop_time == 0.5
    assert sc.parameters["controller"]["variant"] == "passive"
    assert sc.parameters["road"] == pneucosim.load(PAPER).parameters["road"]  # merged, not replaced
    with pytest.raises(pneucosim.ScenarioError, match="'stop_tme': not a scenario field"):
        pneucosim.load(PAPER, stop_tme=1.0)
    with pytest.raises(pneucosim.ScenarioError, match="step"):
        pneucosim.load(PAPER, step=-1.0)


@pytest.mark.integration
def test_run_in_memory_gives_named_signals_metrics_and_metadata():
    r = pneucosim.run(PAPER, stop_time=0.2)
    assert r.complete and r.error is None and r.folder is None
    assert len(r.signals["time"]) == 201 and r["plant.z_s"] is r.signals["plant.z_s"]
    assert isinstance(r.metrics["rms_acceleration"], float)
    assert set(r.metadata["kernels"]) == {"plant", "controller", "road"}
    assert "rms_acceleration" in repr(r)
    with pytest.raises(KeyError, match="not recorded"):
        r["plant.nope"]
    try:
        import pandas  # noqa: F401
    except ImportError:
        with pytest.raises(ImportError, match="pip install pandas"):
            r.to_frame()
    else:
        frame = r.to_frame()
        assert frame.index.name == "time" and np.array_equal(frame["plant.z_s"].to_numpy(), r["plant.z_s"])


@pytest.mark.integration
def test_a_run_folder_reads_back_bit_for_bit_and_equals_the_commands(tmp_path):
    r = pneucosim.run(PAPER, stop_time=0.2, out=tmp_path / "api", report=False)
    back = pneucosim.read_run(tmp_path / "api")
    assert back.folder == tmp_path / "api" and back.complete
    assert list(back.signals) == list(r.signals)
    for k, v in r.signals.items():
        assert np.array_equal(back.signals[k], v), k
    assert back.metrics == r.metrics
    short = tmp_path / "short.toml"
    short.write_text(PAPER.read_text().replace('system = "paper-loop.ssd"', f'system = "{ROOT}/scenarios/paper-loop.ssd"')
                     .replace("stop_time = 10.0", "stop_time = 0.2"))  # fmt: skip
    subprocess.run([str(Path(sys.executable).parent / "pneucosim"), "run", str(short), "--out",
                    str(tmp_path / "cli"), "--quiet"], check=True)  # fmt: skip
    assert (tmp_path / "cli" / "results.csv").read_bytes() == (tmp_path / "api" / "results.csv").read_bytes()


def test_read_run_refuses_a_folder_that_is_not_a_run(tmp_path):
    with pytest.raises(pneucosim.ScenarioError, match="not a run folder: no results.csv, no metadata.json"):
        pneucosim.read_run(tmp_path)


def test_read_run_keeps_what_an_interrupted_run_recorded(tmp_path):
    (tmp_path / "metadata.json").write_text('{"run": {"status": "interrupted", "complete": false}}')
    (tmp_path / "results.csv").write_text(
        '"time","plant.z_s"\n0.0,0.05\n0.001,0.049\n0.002,0.0'
    )  # a torn row
    r = pneucosim.read_run(tmp_path)
    assert not r.complete and r.metrics == {}
    assert r.signals["time"].tolist() == [0.0, 0.001, 0.002]
    (tmp_path / "results.csv").write_text('"time","plant.z_s"\n0.0,0.05\n0.001,')
    assert pneucosim.read_run(tmp_path).signals["plant.z_s"].tolist() == [0.05]


def test_a_table_shows_rows_columns_and_markdown():
    t = pneucosim.Table(
        [{"variant": "passive", "rms": 1.118}, {"variant": "proposed", "rms": None}], title="x"
    )
    assert t.columns == ["variant", "rms"] and len(t) == 2 and t[0]["variant"] == "passive"
    assert np.isnan(t.column("rms")[1]) and t.column("rms")[0] == 1.118
    assert "| passive | 1.118 |" in str(t) and "| proposed | — |" in str(t)


@pytest.mark.integration
def test_plot_draws_one_axis_per_signal_with_every_result():
    r = pneucosim.run(PAPER, stop_time=0.1)
    fig = pneucosim.plot({"a": r, "b": r}, signals=["plant.z_s", "controller.u"])
    assert len(fig.axes) == 2 and [ln.get_label() for ln in fig.axes[0].lines] == ["a", "b"]
    with pytest.raises(KeyError, match="plant.nope"):
        pneucosim.plot(r, signals=["plant.nope"])
    import matplotlib.pyplot as plt

    plt.close("all")


@pytest.mark.integration
def test_metadata_names_the_kernel_path_of_each_fmu():
    """pythonfmu FMUs name their compiled library (the valve has none); native FMUs say they are C."""
    r = pneucosim.run(PAPER, stop_time=0.05)
    assert set(r.metadata["kernels"]) == {"plant", "controller", "road"}
    assert all(v.startswith("native (libpneucosim_kernels-") for v in r.metadata["kernels"].values())
    native = pneucosim.run(PAPER, stop_time=0.05, system=ROOT / "scenarios" / "paper-loop-native.ssd")
    assert native.metadata["kernels"] == dict.fromkeys(("road", "plant", "controller", "valve"),
                                                       "native FMU (C kernels, no Python)")  # fmt: skip
