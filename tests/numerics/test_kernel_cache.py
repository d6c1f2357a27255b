"""The kernel cache (fmus/numerics/native): a bad library in it is found, compiled again or removed, never loaded and
never bundled into an FMU.

Every test works on a cache of its own (``XDG_CACHE_HOME`` in a temporary folder), so the user's is never
touched. The bad libraries are those met in practice: a truncated file (it used to kill ``reference`` with
SIGBUS), a foreign library under the right name (an ``AttributeError`` traceback, then an FMU that failed at
t = 0), a library whose record does not match it, and a foreign one with a forged record (found only when
loaded).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from pneucosim.fmus.numerics import native

ROOT = Path(__file__).resolve().parents[2]
CC = os.environ.get("CC") or "cc"

pytestmark = pytest.mark.skipif(shutil.which(CC) is None, reason=f"no C compiler ({CC}): nothing is cached")

FOREIGN_C = "int pnc_something_else(void) { return 1; }\n"


def _env(tmp: Path, **extra) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "PNEUCOSIM_KERNELS"}
    return {**env, "XDG_CACHE_HOME": str(tmp / "cache"), **extra}


def _cached(tmp: Path) -> Path:
    """Where the library lies in the cache of ``_env(tmp)``."""
    return tmp / "cache" / "pneucosim" / "kernels" / native.platform_tag() / native.library_name()


def _foreign(tmp: Path, dest: Path) -> None:
    src = tmp / "foreign.c"
    src.write_text(FOREIGN_C)
    subprocess.run([CC, "-shared", "-fPIC", "-o", str(dest), str(src)], check=True, capture_output=True)


def _poison(kind: str, tmp: Path) -> Path:
    """A cache holding a bad library of ``kind``; its path."""
    lib = native.compile_library(_cached(tmp).parent)
    record = native.record_path(lib)
    if kind == "truncated":
        lib.write_bytes(lib.read_bytes()[: lib.stat().st_size // 2])
    elif kind == "foreign":  # no record: as a library from elsewhere, or from before records
        _foreign(tmp, lib)
        record.unlink()
    elif kind == "record mismatch":
        rec = json.loads(record.read_text())
        rec["library"] = "0" * 64
        record.write_text(json.dumps(rec))
    elif kind == "forged record":  # the hashes agree: only its symbols give it away
        _foreign(tmp, lib)
        rec = json.loads(record.read_text())
        rec["library"] = hashlib.sha256(lib.read_bytes()).hexdigest()
        record.write_text(json.dumps(rec))
    else:
        raise AssertionError(kind)
    return lib


KINDS = ("truncated", "foreign", "record mismatch", "forged record")


def _cli(*args: str, env: dict, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "pneucosim.orchestrator.cli", *args],
        capture_output=True, text=True, env=env, cwd=ROOT, timeout=timeout,
    )  # fmt: skip


def _exports_every_symbol(lib: Path, tmp: Path) -> bool:
    """Loaded in a child process (a bad library must not take this one down)."""
    proc = subprocess.run(
        [sys.executable, "-c", native.cache._CHECK_SYMBOLS, str(lib), *native.SYMBOLS],
        capture_output=True,
        text=True,
    )
    return proc.returncode == 0 and not proc.stdout.split()


@pytest.mark.parametrize("kind", ["truncated", "foreign", "record mismatch"])
def test_verify_rejects_a_bad_library_before_loading_it(kind, tmp_path):
    lib = _poison(kind, tmp_path)
    with pytest.raises(native.KernelError, match="record"):
        native.verify(lib)


def test_a_fresh_library_has_a_record_that_verifies(tmp_path):
    lib = native.compile_library(tmp_path / "k")
    rec = json.loads(native.record_path(lib).read_text())
    assert rec["library"] == hashlib.sha256(lib.read_bytes()).hexdigest()
    assert rec["symbols"] == list(native.SYMBOLS)
    data, _ = native.verify(lib)
    assert data == lib.read_bytes()
    assert sorted(p.name for p in lib.parent.iterdir()) == sorted([".lock", lib.name, lib.name + ".json"])


@pytest.mark.parametrize("kind", ["truncated", "foreign", "record mismatch"])
def test_compile_library_repairs_a_bad_library_with_a_warning(kind, tmp_path, capsys):
    lib = _poison(kind, tmp_path)
    assert native.compile_library(lib.parent) == lib
    assert "warning: kernel cache:" in capsys.readouterr().err
    native.verify(lib)


@pytest.mark.parametrize("kind", KINDS)
def test_a_command_on_a_bad_cache_compiles_it_again(kind, tmp_path):
    """``pneucosim reference`` (SIGBUS on a truncated library, a traceback on a foreign one) now warns,
    compiles the library again and computes with it."""
    lib = _poison(kind, tmp_path)
    proc = _cli("reference", "scenarios/paper-sine.toml", "--out", str(tmp_path / "o"), env=_env(tmp_path))
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    assert "warning: kernel cache:" in proc.stderr
    native.verify(lib)
    assert _exports_every_symbol(lib, tmp_path)
    meta = json.loads((tmp_path / "o" / "metadata.json").read_text())
    assert f"native ({lib.name})" in json.dumps(meta)


@pytest.mark.parametrize("mode", ["auto", "native"])
def test_a_bad_cache_without_a_compiler_is_removed_and_said(mode, tmp_path):
    """No compiler to repair it: the bad library is removed; auto computes in Python, native exits 2; both
    with a message, neither with a traceback."""
    lib = _poison("truncated", tmp_path)
    env = _env(tmp_path, CC=str(tmp_path / "no-such-cc"), PNEUCOSIM_KERNELS=mode)
    code = "from pneucosim.fmus.numerics import native; print(native.describe())"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    if mode == "auto":
        assert proc.returncode == 0, proc.stderr
        assert proc.stdout.startswith("python (") and "removed it" in proc.stdout
    else:
        proc = _cli("reference", "scenarios/paper-sine.toml", "--out", str(tmp_path / "o"), env=env)
        assert proc.returncode == 2, proc.stderr
        assert "PNEUCOSIM_KERNELS=native, but the kernels cannot be loaded" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not lib.exists() and not native.record_path(lib).exists()


def _bundled(fmu: Path) -> dict[str, bytes]:
    with zipfile.ZipFile(fmu) as z:
        prefix = f"/fmus/numerics/native/{native.platform_tag()}/"
        return {n.rsplit("/", 1)[1]: z.read(n) for n in z.namelist() if prefix in n and not n.endswith("/")}


@pytest.mark.integration
@pytest.mark.parametrize("kind", KINDS)
def test_build_bundles_only_a_verified_library(kind, tmp_path):
    """``pneucosim build`` on a bad cache: every FMU carries the library compiled again, with its record,
    and the PneumaticQuarterCar FMU runs on it (it failed at t = 0 with the foreign one)."""
    _poison(kind, tmp_path)
    env = _env(tmp_path)
    proc = _cli("build", "--out", str(tmp_path / "fmus"), env=env)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr and "warning: kernel cache:" in proc.stderr
    name = native.library_name()
    for model in ("PneumaticQuarterCar", "RoadProfile", "AdaptiveFuzzyController"):
        files = _bundled(tmp_path / "fmus" / f"{model}.fmu")
        assert sorted(files) == [name, name + ".json"], model
        assert json.loads(files[name + ".json"])["library"] == hashlib.sha256(files[name]).hexdigest()
        (tmp_path / model).write_bytes(files[name])
        assert _exports_every_symbol(tmp_path / model, tmp_path), model
    code = (
        "import sys, fmpy; r = fmpy.simulate_fmu(sys.argv[1], stop_time=0.01, step_size=1e-3); "
        "print(r['time'][-1])"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code, str(tmp_path / "fmus" / "PneumaticQuarterCar.fmu")],
        capture_output=True, text=True, env={**env, "PNEUCOSIM_KERNELS": "native"}, cwd=tmp_path,
    )  # fmt: skip
    assert proc.returncode == 0 and float(proc.stdout) == pytest.approx(0.01), proc.stderr


@pytest.mark.integration
def test_build_on_a_bad_cache_without_a_compiler_bundles_nothing(tmp_path):
    lib = _poison("foreign", tmp_path)
    proc = _cli("build", "--out", str(tmp_path / "fmus"), env=_env(tmp_path, CC=str(tmp_path / "no-cc")))
    assert proc.returncode == 0, proc.stderr
    assert "warning: FMUs built without compiled kernels (they will run in Python)" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not _bundled(tmp_path / "fmus" / "PneumaticQuarterCar.fmu")
    assert not lib.exists()


@pytest.mark.integration
def test_an_fmu_checks_its_bundled_library_before_loading_it(tmp_path):
    """An FMU whose library was altered after the build computes in Python (auto) or fails with a message
    (native); it never loads the altered library."""
    env = _env(tmp_path)
    assert _cli("build", "--out", str(tmp_path / "fmus"), env=env).returncode == 0
    fmu, bad = tmp_path / "fmus" / "PneumaticQuarterCar.fmu", tmp_path / "bad.fmu"
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(bad, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            kernels = item.filename.endswith(native.library_name())  # not the FMU's binaries/
            dst.writestr(item, data[: len(data) // 2] if kernels else data)
    code = (
        "import sys, fmpy\n"
        "def log(env, name, status, category, message): print(message)\n"
        "r = fmpy.simulate_fmu(sys.argv[1], stop_time=0.01, step_size=1e-3, logger=log, debug_logging=True)\n"
        "print(r['time'][-1])"
    )
    runs = {
        mode: subprocess.run(
            [sys.executable, "-c", code, str(bad)],
            capture_output=True,
            text=True,
            env={**env, "PNEUCOSIM_KERNELS": mode},
            cwd=tmp_path,
        )  # fmt: skip
        for mode in ("auto", "native")
    }
    assert runs["auto"].returncode == 0, runs["auto"].stderr
    assert runs["native"].returncode != 0 and runs["native"].returncode > 0  # an FMI error, not a signal
    assert "is not the library its record describes" in runs["native"].stdout + runs["native"].stderr


def test_concurrent_compiles_give_one_verified_library(tmp_path):
    """Four processes compile into one empty cache at once: one compiles (under the cache's lock), the
    others find its library; no warning, no temporary file left, and the library verifies."""
    folder = tmp_path / "k"
    code = (
        "import sys; from pneucosim.fmus.numerics import native; print(native.compile_library(sys.argv[1]))"
    )
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", code, str(folder)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for _ in range(4)
    ]
    outs = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), outs
    lib = folder / native.library_name()
    assert {out.strip() for out, _ in outs} == {str(lib)}
    assert not any(err for _, err in outs), outs
    assert sorted(p.name for p in folder.iterdir()) == sorted([".lock", lib.name, lib.name + ".json"])
    native.verify(lib)
