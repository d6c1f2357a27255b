"""Native FMUs: the same four models as FMI 2.0 Co-Simulation FMUs in C, that need no Python at run time.

``pneucosim build --native`` writes them to ``fmus/build/native/``. Each holds

- ``modelDescription.xml``: the pythonfmu FMU's variables (names, value references, causalities, start
  values, descriptions, dependencies), written by the same class, with a ``<SourceFiles>`` entry;
- ``sources/``: ``fmu.c`` (the FMI layer), ``kernels.c`` and ``road_iso.c`` (the equations), ``layout.h``
  (generated from the Python classes, ``fmus/wrappers/layout.py``) and ``model.h`` (which of the four, and the GUID),
  so that any platform can compile it (fmpy does: ``fmpy.build.build_platform_binary``);
- ``binaries/linux64/<model>.so``, compiled here with the host's C compiler (``$CC``, else ``cc``), and
  ``binaries/win64/<model>.dll`` where ``x86_64-w64-mingw32-gcc`` is found.

The flags are the kernels' (no fused multiply-add, no reassociation, no ``-march``), so a native FMU computes
the same bits as the pythonfmu one (``tests/wrappers/test_native_fmus.py`` runs every shipped scenario on both).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import uuid
import zipfile
from pathlib import Path
from xml.dom.minidom import parseString
from xml.etree.ElementTree import SubElement, tostring

from ..numerics import native
from ..numerics.native import cache as native_cache
from . import documentation, layout

HERE = Path(__file__).resolve().parent
DEFAULT_OUT = HERE.parent / "build" / "native"
#: the files of ``sources/``: the FMI entry points (``fmu.c``, beside this module) and the model kernels they
#: include (``fmus/numerics/native/``: kernels.c and its parts, road_iso.c, layout.h); ``model.h`` is written per FMU
#: the parts ``fmu.c`` includes, in its order (one translation unit, as the model description's SourceFiles say)
FMU_PARTS = tuple(HERE / f"fmu_{part}.c" for part in ("log", "models", "controller", "lifecycle", "access"))
SOURCES = {
    **{path.name: path for path in (HERE / "fmu.c", *FMU_PARTS)},
    **{path.name: path for path in (native_cache.SOURCE, *native_cache.PARTS)},
    **{name: native.HERE / name for name in ("road_iso.c", "layout.h")},
}
CFLAGS = ("-O2", "-std=c99", "-ffp-contract=off", "-fno-fast-math", "-fvisibility=hidden", "-shared")
MINGW = "x86_64-w64-mingw32-gcc"
#: a fixed timestamp for every archive member, so that the same sources give the same FMU bytes
_EPOCH = (2026, 1, 1, 0, 0, 0)


class NativeBuildError(RuntimeError):
    """A native FMU could not be compiled."""


def _fmi_headers() -> Path:
    """The FMI 2.0 headers (fmi2Functions.h ...): fmpy ships them for compiling source FMUs."""
    import fmpy  # lazy: fmpy (about 0.1 s to import) only when an FMU is compiled

    return Path(fmpy.__file__).resolve().parent / "c-code"


def _sources(model: str, guid: str, *, null: bool = False) -> dict[str, bytes]:
    files = {name: path.read_bytes() for name, path in SOURCES.items()}
    null_line = "#define PNC_NULL 1 /* steps and outputs compute nothing: an FMI floor for benchmarks */\n"
    files["model.h"] = (
        f"/* which of pneucosim's native FMUs these sources build (written by fmus/wrappers/native_build.py) */\n"
        f'#define PNC_MODEL_{model} 1\n#define PNC_GUID "{guid}"\n' + (null_line if null else "")
    ).encode()
    return files


def _guid(model: str) -> str:
    """A GUID from the model and its sources: the same sources give the same FMU."""
    h = hashlib.sha256(model.encode())
    for path in SOURCES.values():
        h.update(path.read_bytes())
    h.update(layout.render().encode())
    return str(uuid.UUID(h.hexdigest()[:32]))


def _model_description(model: str, guid: str):
    cls = layout.wrapper_class(model)
    with tempfile.TemporaryDirectory() as tmp:
        root = cls(instance_name="build", resources=tmp).to_xml()
    root.set("guid", guid)
    root.set("generationTool", "pneucosim (native C FMU)")
    root.attrib.pop("generationDateAndTime", None)
    cs = root.find("CoSimulation")
    for option, value in {
        "needsExecutionTool": "false",
        "canHandleVariableCommunicationStepSize": "true",
        "canInterpolateInputs": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false",
        "canGetAndSetFMUstate": "true",
        "canSerializeFMUstate": "true",
        "canNotUseMemoryManagementFunctions": "true",
    }.items():
        cs.set(option, value)
    files = SubElement(cs, "SourceFiles")
    SubElement(files, "File", name="fmu.c")
    return root


def _compile(cc: str, src: Path, out: Path) -> None:
    pic = [] if out.suffix == ".dll" else ["-fPIC"]
    args = [cc, *CFLAGS, *pic, "-I", str(_fmi_headers()), "-I", str(src), "-o", str(out), str(src / "fmu.c")]
    if out.suffix != ".dll":
        args.append("-lm")
    try:
        done = subprocess.run(args, capture_output=True, text=True, timeout=300)
    except (OSError, subprocess.SubprocessError) as exc:
        raise NativeBuildError(f"cannot run {cc!r}: {exc}") from exc
    if done.returncode != 0:
        raise NativeBuildError(f"{cc} failed on {src / 'fmu.c'}:\n{done.stderr.strip()[:3000]}")


def build_one(
    model: str, out_dir: Path, *, win64: bool | None = None, null: bool = False
) -> tuple[Path, list[str]]:
    """Build the native FMU of ``model`` into ``out_dir``: its path, and the platforms it has binaries for.

    ``win64``: True requires the mingw-w64 cross-compiler, None uses it where it is found, False skips it.
    ``null``: the same interfaces computing nothing (the FMI floor of ``benchmarks/bench_native.py``).
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    guid = _guid(model)
    sources = _sources(model, guid, null=null)
    cc = os.environ.get("CC") or "cc"
    mingw = shutil.which(MINGW) if win64 is not False else None
    if win64 and not mingw:
        raise NativeBuildError(f"{MINGW} is not on PATH: the win64 binaries need mingw-w64 (Debian: apt-get "
                               "install gcc-mingw-w64-x86-64)")  # fmt: skip
    dest = out_dir / f"{model}.fmu"
    with tempfile.TemporaryDirectory(prefix="pneucosim_native_") as tmp:
        src = Path(tmp) / "sources"
        src.mkdir()
        for name, content in sources.items():
            (src / name).write_bytes(content)
        binaries = {}
        if sys.platform.startswith("linux"):
            _compile(cc, src, Path(tmp) / f"{model}.so")
            binaries["linux64"] = Path(tmp) / f"{model}.so"
        if mingw:
            _compile(mingw, src, Path(tmp) / f"{model}.dll")
            binaries["win64"] = Path(tmp) / f"{model}.dll"
        # a name of this process's own: two builds into one folder never write one archive together
        partial = dest.with_name(f".{dest.stem}-{os.getpid()}.fmu.partial")
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as fmu:

            def put(name: str, data: bytes) -> None:
                fmu.writestr(zipfile.ZipInfo(name, _EPOCH), data, zipfile.ZIP_DEFLATED)

            root = _model_description(model, guid)
            put("modelDescription.xml", parseString(tostring(root, "UTF-8")).toprettyxml(encoding="UTF-8"))
            doc = (layout.wrapper_class(model).__doc__ or "").strip().splitlines()[0]
            put("documentation/index.html", documentation.render_native(model, root, doc).encode())
            for name, content in sorted(sources.items()):
                put(f"sources/{name}", content)
            for platform, lib in sorted(binaries.items()):
                put(f"binaries/{platform}/{lib.name}", lib.read_bytes())
        partial.replace(dest)
    return dest, sorted(binaries)


def build(out_dir: Path | None = None, *, win64: bool | None = None) -> list[tuple[Path, list[str]]]:
    """Build the four native FMUs into ``out_dir`` (default ``fmus/build/native``)."""
    out_dir = Path(out_dir or DEFAULT_OUT)
    return [build_one(model, out_dir, win64=win64) for model in layout.MODELS]


def _digest() -> str:
    h = hashlib.sha256(layout.render().encode())
    for path in SOURCES.values():
        h.update(path.read_bytes())
    h.update(" ".join(CFLAGS).encode() + native.platform_tag().encode())
    return h.hexdigest()


def ensure_built(out_dir: Path | None = None) -> dict[str, Path]:
    """The native FMUs, built where they are missing or their sources changed: model name -> path."""
    out_dir = Path(out_dir or DEFAULT_OUT)
    stamp = out_dir / "sources.sha256"
    fmus = {model: out_dir / f"{model}.fmu" for model in layout.MODELS}
    digest = _digest()
    current = stamp.exists() and stamp.read_text().strip() == digest
    if not (current and all(p.exists() for p in fmus.values())):
        build(out_dir)
        stamp.write_text(digest + "\n")
    return fmus
