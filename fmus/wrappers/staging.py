"""What each pythonfmu FMU of pneucosim holds: a self-contained Python package under a name of its own.

All Python FMUs of a process share one interpreter and one ``sys.modules``, and pythonfmu puts each FMU's
``resources/`` first on ``sys.path``: two FMUs that ship different contents under the same module name break
each other, whichever is imported first wins. So every FMU built here ships its code as one package named
after the FMU and a hash of everything it bundles::

    resources/
      PneumaticQuarterCar_<tag>.py                  the slave module pythonfmu imports (slavemodule.txt)
      pneucosim_pneumaticquartercar_<tag>/          the package: the FMU's modules, with relative imports
        fmus/models/plant.py, fmus/wrappers/slavebase.py, ...
        _pythonfmu/                                 pythonfmu's runtime, the one this FMU's binary was built with

``<tag>`` is the first 12 hex digits of the SHA-256 of the model name and every bundled file (``bundle``), so
two FMUs share a module name only if they ship identical code: any FMU loads beside any other, of this build or
another. pythonfmu's own builder cannot rename its runtime, so the archive is written here (``write_archive``),
with pythonfmu's binaries. Which FMUs there are and when they are built: ``builder``.
"""

from __future__ import annotations

import importlib
import sys
import zipfile
from importlib import metadata
from pathlib import Path
from xml.dom.minidom import parseString
from xml.etree.ElementTree import tostring

from ..numerics import native

ROOT = Path(__file__).resolve().parents[2]

#: FMI capability flags written into every modelDescription.xml
OPTIONS = {"needsExecutionTool": False, "canGetAndSetFMUstate": True, "canSerializeFMUstate": True}

#: pythonfmu's runtime modules (its builder and command line stay out of the FMUs)
PYTHONFMU_RUNTIME = ("_version", "default_experiment", "enums", "fmi2slave", "logmsg", "variables")
PYTHONFMU_INIT = '''"""pythonfmu's runtime, bundled with this FMU under a private name (see pneucosim's fmus/wrappers/staging.py)."""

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


def _pythonfmu_dir() -> Path:
    """The installed pythonfmu package, found through its distribution: not ``import pythonfmu``, which
    returns whatever ``sys.modules`` holds, e.g. the copy inside a stock pythonfmu FMU this process ran
    (its extraction folder deleted since)."""
    return Path(metadata.distribution("pythonfmu").locate_file("pythonfmu")).resolve()


def _with_packages(modules) -> set[str]:
    """``modules`` and the ``__init__.py`` of every folder above them: a bundled module's relative imports
    (``from ..numerics import native``) need each package on the way."""
    out = set(modules)
    for module in modules:
        folders = Path(module).parent.parts
        out.update("/".join(folders[: i + 1]) + "/__init__.py" for i in range(len(folders)))
    return out


def bundle(spec) -> dict[str, bytes]:
    """Package-relative path -> content of every file the package of FMU ``spec`` (a ``builder.FmuSpec``)
    holds (the package's own ``__init__.py`` aside, which names the tag)."""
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


def stage_resources(spec, stage: Path, pkg: str, tag: str) -> str:
    """Lay out ``resources/`` in ``stage``, the code under the package ``pkg``; return the slave module's name."""
    for name, content in bundle(spec).items():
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


def model_description(stage: Path, slave: str, spec):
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


def write_archive(partial: Path, xml, html: str, stage: Path, spec) -> None:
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
