"""Build the pneucosim FMUs: each one a self-contained Python package under a name of its own.

All Python FMUs of a process share one interpreter and one ``sys.modules``, and pythonfmu puts each FMU's
``resources/`` first on ``sys.path``: two FMUs that ship different contents under the same module name break
each other, whichever is imported first wins. So every FMU built here ships its code as one package named
after the FMU and a hash of everything it bundles::

    resources/
      PneumaticQuarterCar_<tag>.py                  the slave module pythonfmu imports (slavemodule.txt)
      pneucosim_pneumaticquartercar_<tag>/          the package: the FMU's modules, with relative imports
        fmus/models/plant.py, fmus/wrappers/slavebase.py, ...
        _pythonfmu/                                 pythonfmu's runtime, the one this FMU's binary was built with

``<tag>`` is the first 12 hex digits of the SHA-256 of the model name and every bundled file, so two FMUs share
a module name only if they ship identical code: any FMU loads beside any other, of this build or another.
pythonfmu's own builder cannot rename its runtime, so the archive is written here, with pythonfmu's binaries.

``build(out_dir)`` writes one ``<Model>.fmu`` per entry of ``FMUS``; ``ensure_built(out_dir)`` rebuilds only
when the sources an FMU bundles changed (the tags are kept beside the FMUs in ``sources.json``).
"""

from __future__ import annotations

import hashlib
import importlib
import json
import os
import sys
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.dom.minidom import parseString
from xml.etree.ElementTree import tostring

from ..numerics import native
from . import documentation

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_OUT = ROOT / "fmus" / "build"

#: FMI capability flags written into every modelDescription.xml
OPTIONS = {"needsExecutionTool": False, "canGetAndSetFMUstate": True, "canSerializeFMUstate": True}

#: pythonfmu's runtime modules (its builder and command line stay out of the FMUs)
PYTHONFMU_RUNTIME = ("_version", "default_experiment", "enums", "fmi2slave", "logmsg", "variables")
PYTHONFMU_INIT = '''"""pythonfmu's runtime, bundled with this FMU under a private name (see pneucosim's fmus/wrappers/builder.py)."""

from ._version import __version__
from .default_experiment import DefaultExperiment
from .enums import Fmi2Causality, Fmi2Initial, Fmi2Variability
from .fmi2slave import Fmi2Slave
from .variables import Boolean, Integer, Real, String
'''


#: the slave module pythonfmu imports. Its loader also re-runs this file in the module's namespace at every
#: fmi2Instantiate and then releases one reference to that namespace too many (it decrefs the borrowed result of
#: PyModule_GetDict). Each run therefore adds one reference, held by nothing: the count stays at or above the
#: number of referrers, and the namespace lives to the end of the process (one dict per FMU, never freed).
#: A holder object instead (a function appended to a list, as before) gave the count back when the holders were
#: released at exit, which freed the live namespace: glibc's "corrupted double-linked list" abort.
SLAVE_MODULE = '''"""pythonfmu entry point of FMU {model} (pneucosim build {tag})."""

import ctypes

from {pkg}.{wrapper} import {model}  # noqa: F401

ctypes.pythonapi.Py_IncRef(ctypes.py_object(globals()))
'''


@dataclass(frozen=True)
class FmuSpec:
    """One FMU: its model (class) name, wrapper module, the modules it bundles and the host packages it needs."""

    model: str
    #: the wrapper module, a path relative to the repository root
    wrapper: str
    #: every other module it bundles (repository-relative paths)
    modules: tuple[str, ...]
    #: Python packages the host must provide besides the standard library
    needs: tuple[str, ...] = ()
    #: bundles the compiled model kernels (``fmus/numerics/native``) for the build platform
    native: bool = False

    def sources(self) -> list[Path]:
        return [ROOT / m for m in (self.wrapper, *self.modules)]


CONTROLLER_MODULES = (
    "__init__",
    "params",
    "fuzzy",
    "ppf",
    "command_filter",
    "observer",
    "proposed",
    "baselines",
    "lqr",
    "variants",
    "kernels",
    "stepper",
    "core",
)
_BASE = ("fmus/numerics/validation.py", "fmus/wrappers/slavebase.py", "fmus/wrappers/units.py")
_NATIVE = (
    "fmus/numerics/native/__init__.py",
    "fmus/numerics/native/kernels.c",
    "fmus/numerics/native/layout.h",
)
FMUS = (
    FmuSpec(
        "PneumaticQuarterCar",
        "fmus/wrappers/pneumatic_quarter_car_fmu.py",
        _BASE + _NATIVE + ("fmus/numerics/integrators.py", "fmus/models/plant.py"),
        native=True,
    ),
    FmuSpec(
        "ProportionalValve", "fmus/wrappers/proportional_valve_fmu.py", _BASE + ("fmus/models/valve.py",)
    ),
    FmuSpec(
        "RoadProfile",
        "fmus/wrappers/road_profile_fmu.py",
        _BASE + _NATIVE + ("fmus/models/road.py",),
        native=True,
        needs=("numpy",),
    ),
    FmuSpec(
        "AdaptiveFuzzyController",
        "fmus/wrappers/adaptive_fuzzy_controller_fmu.py",
        _BASE
        + _NATIVE
        + ("fmus/numerics/integrators.py",)
        + tuple(f"controller/{m}.py" for m in CONTROLLER_MODULES),
        native=True,
    ),
)


class BuildFailed(RuntimeError):
    """Building an FMU failed (pythonfmu's builder, in its own interpreter): the message holds its stderr."""


def _pythonfmu_dir() -> Path:
    """The installed pythonfmu package, found through its distribution: not ``import pythonfmu``, which
    returns whatever ``sys.modules`` holds, e.g. the copy inside a stock pythonfmu FMU this process ran
    (its extraction folder deleted since)."""
    from importlib import metadata

    return Path(metadata.distribution("pythonfmu").locate_file("pythonfmu")).resolve()


def _with_packages(modules) -> set[str]:
    """``modules`` and the ``__init__.py`` of every folder above them: a bundled module's relative imports
    (``from ..numerics import native``) need each package on the way."""
    out = set(modules)
    for module in modules:
        folders = Path(module).parent.parts
        out.update("/".join(folders[: i + 1]) + "/__init__.py" for i in range(len(folders)))
    return out


def _bundle(spec: FmuSpec) -> dict[str, bytes]:
    """Package-relative path -> content of every file the FMU's package holds (the package's own
    ``__init__.py`` aside, which names the tag)."""
    files = {m: (ROOT / m).read_bytes() for m in sorted(_with_packages((spec.wrapper, *spec.modules)))}
    runtime = _pythonfmu_dir()
    for name in PYTHONFMU_RUNTIME:
        files[f"_pythonfmu/{name}.py"] = (runtime / f"{name}.py").read_bytes()
    files["_pythonfmu/__init__.py"] = PYTHONFMU_INIT.encode()
    if spec.native:
        for name, content in _kernel_files().items():
            files[f"fmus/numerics/native/{native.platform_tag()}/{name}"] = content
        for name, content in _win64_kernel_files().items():  # a Windows CPython loads these instead
            files[f"fmus/numerics/native/{native.WIN64_TAG}/{name}"] = content
    return files


def _win64_kernel_files() -> dict[str, bytes]:
    """The win64 kernels and their record, cross-compiled with mingw-w64, or nothing where it is missing:
    on Windows the FMUs then compute in Python (``pneucosim build`` says so)."""
    try:
        return native.bundle_files_win64()
    except native.KernelError:
        return {}


def _kernel_files() -> dict[str, bytes]:
    """The compiled kernels for this platform and their record (``native.bundle_files``: verified, a bad
    cached library compiled again), or nothing (with a warning) where no verified library can be had: the
    FMUs then compute in Python, with the same results, slower. The FMU checks the library against the
    record again before it loads it."""
    try:
        return native.bundle_files()
    except native.KernelError as exc:
        if not _warned:
            _warned.append(True)
            print(
                f"warning: FMUs built without compiled kernels (they will run in Python): {exc}",
                file=sys.stderr,
            )
        return {}


_warned: list = []


def _digest(spec: FmuSpec) -> str:
    h = hashlib.sha256(spec.model.encode())
    for name, content in sorted(_bundle(spec).items()):
        h.update(b"\0" + name.encode() + b"\0" + content)
    return h.hexdigest()


def package_name(spec: FmuSpec, tag: str) -> str:
    """The FMU's own package name: model and build tag (a valid, lower-case Python identifier)."""
    return f"pneucosim_{spec.model.lower()}_{tag}"


def _stage(spec: FmuSpec, stage: Path, tag: str) -> str:
    """Lay out ``resources/`` in ``stage``; return the slave module's name."""
    pkg = package_name(spec, tag)
    for name, content in _bundle(spec).items():
        target = stage / pkg / name
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(content)
    (stage / pkg / "__init__.py").write_text(
        f'"""FMU {spec.model}, built by pneucosim: its code under a name of its own (build {tag})."""\n'
    )
    slave = f"{spec.model}_{tag}"
    wrapper = Path(spec.wrapper).with_suffix("").as_posix().replace("/", ".")
    (stage / f"{slave}.py").write_text(
        SLAVE_MODULE.format(model=spec.model, tag=tag, pkg=pkg, wrapper=wrapper)
    )
    (stage / "slavemodule.txt").write_text(slave)
    return slave


def _model_description(stage: Path, slave: str, spec: FmuSpec):
    """Import the staged slave module (as a host will) and let the class write its model description."""
    sys.path.insert(0, str(stage))
    try:
        cls = getattr(importlib.import_module(slave), spec.model)
        xml = cls(instance_name="build", resources=str(stage)).to_xml()
    finally:
        sys.path.remove(str(stage))
    for option, value in OPTIONS.items():
        xml.find("CoSimulation").set(option, str(value).lower())
    return xml


def build_one(spec: FmuSpec, out_dir: Path) -> Path:
    """Build one FMU into ``out_dir`` and return its path (in this interpreter: see ``build``)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    tag = _digest(spec)[:12]
    dest = out_dir / f"{spec.model}.fmu"
    with tempfile.TemporaryDirectory(prefix="pneucosim_stage_") as tmp:
        stage = Path(tmp)
        slave = _stage(spec, stage, tag)
        xml = _model_description(stage, slave, spec)
        html = documentation.render(spec, xml, sys.modules[slave])
        # a name of its own: two processes building the same out_dir at once (two commands' ensure_built)
        # wrote one shared .fmu.partial together, and one of them moved the interleaved archive into place
        fd, partial = tempfile.mkstemp(prefix=f".{spec.model}-", suffix=".fmu.partial", dir=out_dir)
        os.close(fd)
        try:
            _write_archive(Path(partial), xml, html, stage, spec)
            os.chmod(partial, 0o644)
            os.replace(partial, dest)
        finally:
            if os.path.exists(partial):
                os.remove(partial)
    return dest


def _write_archive(partial: Path, xml, html: str, stage: Path, spec: FmuSpec) -> None:
    with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as fmu:
        fmu.writestr(
            "modelDescription.xml", parseString(tostring(xml, "UTF-8")).toprettyxml(encoding="UTF-8")
        )
        fmu.writestr("documentation/index.html", html)
        for f in sorted(stage.rglob("*")):
            if f.is_file() and "__pycache__" not in f.parts:
                fmu.write(f, (Path("resources") / f.relative_to(stage)).as_posix())
        binaries = _pythonfmu_dir() / "resources" / "binaries"
        for lib in sorted(p for ext in ("*.so", "*.dll", "*.dylib") for p in binaries.rglob(ext)):
            platform = lib.parent.relative_to(binaries).as_posix()
            fmu.write(lib, f"binaries/{platform}/{spec.model}{lib.suffix}")


def build_script(script: Path, dest: Path, **options) -> Path:
    """Build any pythonfmu script into ``dest`` (an ``.fmu`` path) with pythonfmu's own builder, in a fresh
    interpreter (see ``build``): for FMUs that are not pneucosim's (tests, benchmarks)."""
    import subprocess

    code = (
        "import json, sys; from pythonfmu.builder import FmuBuilder; "
        "print(FmuBuilder.build_FMU(sys.argv[1], dest=sys.argv[2], **json.loads(sys.argv[3])))"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code, str(script), str(dest), json.dumps(options)],
        capture_output=True,
        text=True,
        cwd=Path(script).parent,
    )
    if proc.returncode != 0:
        raise BuildFailed(f"building {script} failed:\n{proc.stderr[-4000:]}")
    return Path(dest)


def build(out_dir: Path | None = None, *, only: tuple[str, ...] | None = None) -> list[Path]:
    """Build every FMU (or those named in ``only``) into ``out_dir`` and record their source hashes.

    The build runs in a fresh interpreter: a process that has loaded an FMU holds that FMU's modules, and
    importing a wrapper to write its model description must find the staged copy, not those.
    """
    import subprocess

    out_dir = Path(out_dir or DEFAULT_OUT)
    specs = [s for s in FMUS if only is None or s.model in only]
    if native.mode() == "native":
        native.library()  # PNEUCOSIM_KERNELS=native and no kernels: say so here (KernelError), not in the build
    proc = subprocess.run(
        [sys.executable, "-m", "pneucosim.fmus.wrappers.builder", str(out_dir), *[s.model for s in specs]],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    if proc.returncode != 0:
        raise BuildFailed(f"building the FMUs failed:\n{proc.stderr[-4000:]}")
    for line in proc.stderr.splitlines():  # the build's warnings (no compiled kernels) reach the user
        if line.startswith("warning:"):
            print(line, file=sys.stderr)
    return [out_dir / f"{s.model}.fmu" for s in specs]


def _build_here(out_dir: Path, models: list[str]) -> None:
    specs = [s for s in FMUS if s.model in models]
    for spec in specs:
        build_one(spec, out_dir)
    _write_hashes(out_dir, {spec.model: _digest(spec) for spec in specs})


def _read_hashes(out_dir: Path) -> dict:
    try:
        return json.loads((out_dir / "sources.json").read_text())
    except (OSError, ValueError):
        return {}


def _write_hashes(out_dir: Path, new: dict) -> None:
    hashes = _read_hashes(out_dir)
    hashes.update(new)
    fd, tmp = tempfile.mkstemp(prefix=".sources-", suffix=".json", dir=out_dir)
    with os.fdopen(fd, "w") as f:  # whole or not at all: a concurrent ensure_built reads it
        f.write(json.dumps(hashes, indent=1, sort_keys=True))
    os.chmod(tmp, 0o644)
    os.replace(tmp, out_dir / "sources.json")


def ensure_built(out_dir: Path | None = None) -> tuple[dict[str, Path], list[Path]]:
    """Build the FMUs that are missing or whose sources changed.

    Returns
    -------
    fmus : dict
        model name -> FMU path, for every FMU.
    rebuilt : list of Path
        The FMUs that were (re)built now.
    """
    out_dir = Path(out_dir or DEFAULT_OUT)
    hashes = _read_hashes(out_dir)
    stale = tuple(
        s.model
        for s in FMUS
        if not (out_dir / f"{s.model}.fmu").exists() or hashes.get(s.model) != _digest(s)
    )
    rebuilt = build(out_dir, only=stale) if stale else []
    return {s.model: out_dir / f"{s.model}.fmu" for s in FMUS}, rebuilt


if __name__ == "__main__":
    _build_here(Path(sys.argv[1]), sys.argv[2:] or [s.model for s in FMUS])
