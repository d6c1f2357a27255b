"""Compiled model kernels: ``kernels.c``, a plain C library called through ``ctypes``.

The Python modules stay the specification and the fallback; the C functions repeat their arithmetic
operation for operation, compiled without fused multiply-add or reassociation, so both paths give the
same bits (the tests run every shipped scenario both ways and compare ``results.csv`` byte for byte).

Why a C library through ``ctypes`` and not an extension module: it is tied to no Python ABI (the FMUs
run on any CPython 3.8+), it needs nothing on the host but the C library (the controller FMU needs no
numpy), and it can be compiled once and shipped inside an FMU. Cython or a CPython extension would need a
build per Python minor; numba would be a heavy host dependency and compiles with its own math library.

Where the library comes from, first found wins:

1. ``<platform>/libpneucosim_kernels-<hash>.so`` beside this file: what ``pneucosim build`` bundles in each
   FMU (``<hash>`` is that of ``kernels.c`` and the compiler flags, so a stale library is never loaded);
2. outside an FMU, the user cache (``$XDG_CACHE_HOME/pneucosim/kernels/``, else ``~/.cache/...``),
   compiled there with the host's C compiler (``$CC``, else ``cc``) the first time it is needed.

``PNEUCOSIM_KERNELS`` chooses: ``auto`` (default: native when it loads, else Python), ``native`` (an
error if it cannot load) or ``python`` (the pure-Python path, for comparison).
"""

from __future__ import annotations

import array
import ctypes
import hashlib
import os
import subprocess
import sys
import sysconfig
import tempfile
import threading
from dataclasses import fields
from pathlib import Path

HERE = Path(__file__).resolve().parent
SOURCE = HERE / "kernels.c"
#: every file the library is compiled from (kernels.c includes the generated layout.h)
SOURCES = (SOURCE, HERE / "layout.h")
#: no fused multiply-add, no reassociation: the C arithmetic is the Python arithmetic
CFLAGS = ("-O2", "-std=c99", "-fPIC", "-shared", "-ffp-contract=off", "-fno-fast-math")
MODES = ("auto", "native", "python")
SUFFIX = ".dll" if sys.platform == "win32" else (".dylib" if sys.platform == "darwin" else ".so")

#: ``void road(double t, double *z)``: z_r and zdot_r at t; ``int poll(void)``: nonzero to stop
ROAD_CALLBACK = ctypes.CFUNCTYPE(None, ctypes.c_double, ctypes.POINTER(ctypes.c_double))
POLL_CALLBACK = ctypes.CFUNCTYPE(ctypes.c_int)

_LOAD_LOCK = threading.Lock()
_state = {"mode": None, "lib": None, "why": None, "loaded": False}


class KernelError(RuntimeError):
    """The native kernels were required (``PNEUCOSIM_KERNELS=native``) and cannot be loaded."""


def platform_tag() -> str:
    return sysconfig.get_platform().replace("-", "_").replace(".", "_")


def source_hash() -> str:
    h = hashlib.sha256(b"".join(f.read_bytes() for f in SOURCES))
    h.update(" ".join(CFLAGS).encode())
    return h.hexdigest()[:16]


def library_name() -> str:
    return f"libpneucosim_kernels-{source_hash()}{SUFFIX}"


def _inside_fmu() -> bool:
    """Bundled in an FMU, this package is ``pneucosim_<model>_<tag>.fmus.native``, never compiled into."""
    return not (__package__ or "").startswith("pneucosim.")


def _cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "pneucosim" / "kernels" / platform_tag()


def compile_library(dest_dir: Path) -> Path:
    """Compile ``kernels.c`` into ``dest_dir`` (atomically: concurrent processes are safe); its path.
    Raises ``KernelError`` with the compiler's message if it fails."""
    dest_dir = Path(dest_dir)
    dest = dest_dir / library_name()
    if dest.exists():
        return dest
    dest_dir.mkdir(parents=True, exist_ok=True)
    cc = os.environ.get("CC") or "cc"
    fd, tmp = tempfile.mkstemp(prefix=".kernels-", suffix=SUFFIX, dir=dest_dir)
    os.close(fd)
    try:
        done = subprocess.run(
            [cc, *CFLAGS, "-o", tmp, str(SOURCE), "-lm"], capture_output=True, text=True, timeout=120
        )
        if done.returncode != 0:
            raise KernelError(f"{cc} failed on {SOURCE}: {done.stderr.strip()[:2000]}")
        os.replace(tmp, dest)
    except (OSError, subprocess.SubprocessError) as exc:
        raise KernelError(f"cannot compile {SOURCE} with {cc!r}: {exc}") from exc
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
    return dest


def locate() -> Path:
    """The library to load: the bundled one, else the cached one, compiled now if need be (``KernelError``
    if that fails)."""
    bundled = HERE / platform_tag() / library_name()
    if bundled.exists():
        return bundled
    if _inside_fmu():
        raise KernelError(f"this FMU carries no kernel library for {platform_tag()} ({bundled.name})")
    return compile_library(_cache_dir())


def _load(path: Path):
    lib = ctypes.CDLL(str(path))
    d, i, p, lp = ctypes.c_double, ctypes.c_int, ctypes.c_void_p, ctypes.POINTER(ctypes.c_long)
    signatures = {
        "pnc_controller_advance": (i, p, p, p, d, d, lp, ctypes.POINTER(d)),
        "pnc_controller_continuous": (i, p, p, p, d, p, p),
        "pnc_controller_outputs": (i, p, p, p, d, p),
        "pnc_controller_flags": (i, p, p, p, d, p),
        "pnc_plant_advance": (p, d, p, d, p),
        "pnc_road_iso": (p, d, p),
        "pnc_loop_rhs": (i, p, p, p, d, p, d, d, p),
        "pnc_reference_dop853": (
            (i, p, p, p, i, p, ROAD_CALLBACK, p, i, d, d, p, d, p, d, i, p, p, p, p, POLL_CALLBACK)
        ),
    }
    for name, args in signatures.items():
        f = getattr(lib, name)
        f.argtypes, f.restype = args, i
    for name in ("pnc_gains_size", "pnc_plant_size", "pnc_valve_size"):
        getattr(lib, name).restype = i
    return lib


def mode() -> str:
    if _state["mode"] is None:
        m = os.environ.get("PNEUCOSIM_KERNELS", "auto").strip().lower() or "auto"
        if m not in MODES:
            raise KernelError(f"PNEUCOSIM_KERNELS = {m!r}: must be one of {', '.join(MODES)}")
        _state["mode"] = m
    return _state["mode"]


def select(m: str) -> None:
    """Use ``m`` (one of ``MODES``) from now on in this process (tests compare the paths this way)."""
    if m not in MODES:
        raise KernelError(f"kernel mode {m!r}: must be one of {', '.join(MODES)}")
    _state["mode"] = m


def library():
    """The loaded kernel library, or None where the Python path is to be used."""
    m = mode()
    if m == "python":
        return None
    if not _state["loaded"]:
        with _LOAD_LOCK:  # one thread compiles and loads; the others wait for it
            if not _state["loaded"]:
                try:
                    _state["lib"] = _load(locate())
                except (KernelError, OSError) as exc:
                    _state["why"] = str(exc)
                _state["loaded"] = True
    if _state["lib"] is None and m == "native":
        raise KernelError(f"PNEUCOSIM_KERNELS=native, but the kernels cannot be loaded: {_state['why']}")
    return _state["lib"]


def describe() -> str:
    """One line for the run's metadata: which path this process computes with, and why."""
    lib = library() if mode() != "python" else None
    if lib is not None:
        return f"native ({Path(lib._name).name})"
    return "python (PNEUCOSIM_KERNELS=python)" if mode() == "python" else f"python ({_state['why']})"


_ARRAY_TYPES: dict = {}


def doubles(values) -> ctypes.Array:
    """A C array of doubles holding ``values`` (over an ``array.array``: three times faster to fill than
    the ctypes constructor, which counts at 51 states and a few calls per step)."""
    n = max(1, len(values))
    kind = _ARRAY_TYPES.get(n)
    if kind is None:
        kind = _ARRAY_TYPES[n] = ctypes.c_double * n
    return kind.from_buffer(array.array("d", values) if len(values) else array.array("d", [0.0]))


def check_size(name: str, values: list) -> None:
    """The parameter array matches the C struct ``name`` (``gains``, ``plant`` or ``valve``)."""
    expected = getattr(library(), f"pnc_{name}_size")()
    if len(values) != expected:
        raise KernelError(f"{name}: {len(values)} parameters, the kernel library expects {expected}")


_ARRAYS: dict = {}


def params_array(p, struct: str, extra=None):
    """The parameter dataclass ``p`` as the C struct ``struct`` takes it: its numeric fields in order (text
    fields left out), then ``extra(p)``. Cached per object; None where the Python path is used."""
    lib = library()
    entry = _ARRAYS.get(id(p))
    if entry is not None and entry[0] is p and entry[1] is lib:
        return entry[2]
    arr = None
    if lib is not None:
        values = [getattr(p, f.name) for f in fields(p) if not isinstance(getattr(p, f.name), str)]
        values += list(extra(p)) if extra else []
        check_size(struct, values)
        arr = doubles(values)
    if len(_ARRAYS) > 64:
        _ARRAYS.clear()
    _ARRAYS[id(p)] = (p, lib, arr)  # the entry keeps p alive: its id is not reused while it is cached
    return arr
