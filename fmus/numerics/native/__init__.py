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

The library is used only when its bytes and sources match its record and it exports every symbol
(``cache``: the sources, the records, the cache and the compilation; here: which library is loaded, and how).
A cached library that fails is compiled again, with a warning; one that cannot be is removed, and the Python
path computes.

``PNEUCOSIM_KERNELS`` chooses: ``auto`` (default: native when it loads, else Python), ``native`` (an
error if it cannot load) or ``python`` (the pure-Python path, for comparison).

A model holds two backends behind the same calls, a Python one (the specification) and a native one over
the library (``controller/kernels.py``, ``fmus/models/plant.py``); ``backend`` chooses between them once, where the
library loads, so that no function of a model asks which path it is on.
"""

from __future__ import annotations

import _ctypes
import array
import ctypes
import os
import shutil
import sys
import threading
from dataclasses import fields
from pathlib import Path

from .cache import (
    HERE,
    MINGW,
    SIGNATURES,
    SIZES,
    SYMBOLS,
    WIN64_TAG,
    KernelError,
    cache_dir,
    compile_library,
    discard,
    library_name,
    platform_tag,
    record_path,
    verify,
)

MODES = ("auto", "native", "python")

#: ``void road(double t, double *z)``: z_r and zdot_r at t; ``int poll(void)``: nonzero to stop
ROAD_CALLBACK = ctypes.CFUNCTYPE(None, ctypes.c_double, ctypes.POINTER(ctypes.c_double))
POLL_CALLBACK = ctypes.CFUNCTYPE(ctypes.c_int)

_LOAD_LOCK = threading.Lock()
_state = {"mode": None, "lib": None, "why": None, "loaded": False, "backends": {}}


def _inside_fmu() -> bool:
    """Bundled in an FMU, this package is ``pneucosim_<model>_<tag>.fmus.numerics.native``, never compiled into."""
    return not (__package__ or "").startswith("pneucosim.")


def locate() -> Path:
    """The library to load, checked against its record: the bundled one, else the cached one, compiled now
    if need be (``KernelError`` if that fails)."""
    bundled = HERE / platform_tag() / library_name()
    if _inside_fmu():
        if not bundled.exists():
            raise KernelError(f"this FMU carries no kernel library for {platform_tag()} ({bundled.name})")
        verify(bundled)
        return bundled
    if bundled.exists():
        try:
            verify(bundled)
            return bundled
        except KernelError:
            pass  # a checkout's stray library: the cache's is used
    return compile_library(cache_dir())


def _ctype(code: str):
    d, i, p = ctypes.c_double, ctypes.c_int, ctypes.c_void_p
    return {"d": d, "i": i, "p": p, "lp": ctypes.POINTER(ctypes.c_long), "pd": ctypes.POINTER(d),
            "road": ROAD_CALLBACK, "poll": POLL_CALLBACK}[code]  # fmt: skip


def _load(path: Path):
    """Load ``path`` and declare its functions; ``KernelError`` (the library unloaded again where the
    platform allows) if it does not load or lacks a symbol."""
    try:
        lib = ctypes.CDLL(str(path))
    except OSError as exc:
        raise KernelError(f"{path} does not load: {exc}") from None
    missing = [name for name in SYMBOLS if not hasattr(lib, name)]
    if missing:
        _unload(lib)
        raise KernelError(f"{path} is not pneucosim's kernel library: it lacks {', '.join(missing)}")
    for name, args in SIGNATURES.items():
        f = getattr(lib, name)
        f.argtypes, f.restype = [_ctype(a) for a in args], ctypes.c_int
    for name in SIZES:
        getattr(lib, name).restype = ctypes.c_int
    return lib


def _unload(lib) -> None:
    """Unload a library that failed, so that the same path loads its replacement (dlopen answers a path it
    has open with the library already loaded)."""
    close = getattr(_ctypes, "dlclose", None) or getattr(_ctypes, "FreeLibrary", None)
    if close is not None:
        try:
            close(lib._handle)
        except OSError:
            pass


def load_verified():
    """The verified library, loaded, and its path: a cached one that fails when loaded is removed and
    compiled again once (``KernelError`` where that fails too, or inside an FMU)."""
    path = locate()
    try:
        return _load(path), path
    except KernelError as exc:
        if _inside_fmu() or path.parent != cache_dir():
            raise
        discard(path)
        print(f"warning: kernel cache: {exc}; removed it, compiling it again", file=sys.stderr)
        path = compile_library(path.parent)
        return _load(path), path


def bundle_files() -> dict[str, bytes]:
    """What an FMU bundles for this platform: the verified library and its record, file name -> bytes
    (verified as read, loaded once, so a library that changes meanwhile is not taken). ``KernelError`` if
    no verified library can be had."""
    _, path = load_verified()
    data, record = verify(path)
    return {path.name: data, record_path(path).name: record}


def bundle_files_win64() -> dict[str, bytes]:
    """The win64 DLL and its record, file name -> bytes, cross-compiled into the cache (``KernelError``
    where mingw-w64 is missing or fails). A 64-bit Windows CPython finds them under ``WIN64_TAG``."""
    if shutil.which(MINGW) is None:
        raise KernelError(f"{MINGW} is not on PATH (Debian: apt-get install gcc-mingw-w64-x86-64)")
    path = compile_library(cache_dir().parent / WIN64_TAG, "win64")
    data, record = verify(path)
    return {path.name: data, record_path(path).name: record}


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
    _state["backends"] = {}  # chosen again, for this mode


def library():
    """The loaded kernel library, or None where the Python path is to be used."""
    m = mode()
    if m == "python":
        return None
    if not _state["loaded"]:
        with _LOAD_LOCK:  # one thread compiles and loads; the others wait for it
            if not _state["loaded"]:
                try:
                    _state["lib"] = load_verified()[0]
                except (KernelError, OSError) as exc:
                    _state["why"] = str(exc)
                _state["loaded"] = True
    if _state["lib"] is None and m == "native":
        raise KernelError(f"PNEUCOSIM_KERNELS=native, but the kernels cannot be loaded: {_state['why']}")
    return _state["lib"]


def backend(python, native):
    """A model's backend for this process: ``native(library)`` where the kernels load, else ``python()``.

    Chosen on a model's first call, after the library loads (or fails to, under ``library``'s rules), and
    kept until ``select`` sets another mode: ``python`` and ``native`` are the two backend classes, with the
    same calls and the same bits.
    """
    chosen = _state["backends"].get(python)
    if chosen is None:
        lib = library()
        chosen = _state["backends"][python] = python() if lib is None else native(lib)
    return chosen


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
