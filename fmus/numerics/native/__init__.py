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

Every library comes with its record, ``<library>.json``, written when it was compiled: the SHA-256 of the
library and of the sources and flags it was compiled from, and the symbols it was checked to export. A
library is used only when its bytes and sources match its record (checked before it is loaded, so a
truncated or foreign file is never mapped) and it exports every symbol (checked when it is loaded). A
cached library that fails is compiled again, with a warning; one that cannot be is removed, and the Python
path computes. The cache is written atomically (a temporary file in the same folder, then ``os.replace``)
under a lock, so concurrent processes neither see a partial library nor compile it twice.

``PNEUCOSIM_KERNELS`` chooses: ``auto`` (default: native when it loads, else Python), ``native`` (an
error if it cannot load) or ``python`` (the pure-Python path, for comparison).

A model holds two backends behind the same calls, a Python one (the specification) and a native one over
the library (``controller/kernels.py``, ``fmus/models/plant.py``); ``backend`` chooses between them once, where the
library loads, so that no function of a model asks which path it is on.
"""

from __future__ import annotations

import array
import ctypes
import hashlib
import json
import os
import re
import shutil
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

#: what the library exports: every function ``_load`` declares
SIGNATURES = {
    "pnc_controller_advance": ("i", "p", "p", "p", "d", "d", "lp", "pd"),
    "pnc_controller_continuous": ("i", "p", "p", "p", "d", "p", "p"),
    "pnc_controller_outputs": ("i", "p", "p", "p", "d", "p"),
    "pnc_controller_flags": ("i", "p", "p", "p", "d", "p"),
    "pnc_plant_advance": ("p", "d", "p", "d", "p"),
    "pnc_road_iso": ("p", "d", "p"),
    "pnc_loop_rhs": ("i", "p", "p", "p", "d", "p", "d", "d", "p"),
    "pnc_reference_dop853": (
        (
            "i",
            "p",
            "p",
            "p",
            "i",
            "p",
            "road",
            "p",
            "i",
            "d",
            "d",
            "p",
            "d",
            "p",
            "d",
            "i",
            "p",
            "p",
            "p",
            "p",
        )
        + ("poll",)
    ),
}
SIZES = ("pnc_gains_size", "pnc_plant_size", "pnc_valve_size")
SYMBOLS = (*SIGNATURES, *SIZES)
#: a fresh library's exports, checked in a child process (a bad compiler output must not crash this one)
_CHECK_SYMBOLS = (
    "import ctypes, sys; lib = ctypes.CDLL(sys.argv[1]); "
    "print(' '.join(s for s in sys.argv[2:] if not hasattr(lib, s)))"
)

_LOAD_LOCK = threading.Lock()
_state = {"mode": None, "lib": None, "why": None, "loaded": False, "backends": {}}


class KernelError(RuntimeError):
    """The native kernels were required (``PNEUCOSIM_KERNELS=native``) and cannot be loaded."""


def platform_tag() -> str:
    return sysconfig.get_platform().replace("-", "_").replace(".", "_")


def source_hash() -> str:
    h = hashlib.sha256(b"".join(f.read_bytes() for f in SOURCES))
    h.update(" ".join(CFLAGS).encode())
    return h.hexdigest()[:16]


def library_name(target: str = "host") -> str:
    """The library's file name for this platform, or for ``target = "win64"`` (cross-compiled)."""
    return f"libpneucosim_kernels-{source_hash()}{'.dll' if target == 'win64' else SUFFIX}"


#: the cross-compiler of the win64 kernels that the pythonfmu FMUs bundle beside this platform's (mingw-w64)
MINGW = "x86_64-w64-mingw32-gcc"
#: ``platform_tag()`` of a 64-bit Windows CPython: where its FMU looks for the bundled library
WIN64_TAG = "win_amd64"


def _inside_fmu() -> bool:
    """Bundled in an FMU, this package is ``pneucosim_<model>_<tag>.fmus.numerics.native``, never compiled into."""
    return not (__package__ or "").startswith("pneucosim.")


def _cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "pneucosim" / "kernels" / platform_tag()


def record_path(lib: Path) -> Path:
    """The record of ``lib`` (its hashes and symbols), beside it."""
    return lib.with_name(lib.name + ".json")


def _sources_sha256() -> str:
    h = hashlib.sha256(b"".join(f.read_bytes() for f in SOURCES))
    h.update(" ".join(CFLAGS).encode())
    return h.hexdigest()


def _check_record(data: bytes, record: bytes) -> None:
    """``data`` is the library that ``record`` describes, compiled from today's sources (``KernelError``)."""
    try:
        rec = json.loads(record)
        lib_sha, src_sha, symbols = rec["library"], rec["sources"], rec["symbols"]
    except (ValueError, TypeError, KeyError) as exc:
        raise KernelError(f"its record is unreadable ({exc})") from None
    if src_sha != _sources_sha256():
        raise KernelError("its record names other sources or flags")
    if not isinstance(symbols, list) or set(SYMBOLS) - set(symbols):
        raise KernelError("its record lacks some of the kernels' symbols")
    if hashlib.sha256(data).hexdigest() != lib_sha:
        raise KernelError(f"its SHA-256 is not the recorded one ({len(data)} bytes)")


def verify(lib: Path) -> tuple[bytes, bytes]:
    """Check ``lib`` against its record without loading it; its bytes and its record's bytes.

    Raises ``KernelError`` with the reason where the library or its record is missing, the record names
    other sources, or the bytes are not the recorded ones (a truncated, altered or foreign file).
    """
    lib = Path(lib)
    try:
        data = lib.read_bytes()
    except OSError as exc:
        raise KernelError(f"{lib} cannot be read ({exc.strerror or exc})") from None
    try:
        record = record_path(lib).read_bytes()
    except OSError:
        raise KernelError(f"{lib} has no record of its compilation ({record_path(lib).name})") from None
    try:
        _check_record(data, record)
    except KernelError as exc:
        raise KernelError(f"{lib} is not the library its record describes: {exc}") from None
    return data, record


def _write_atomically(dest: Path, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{dest.name}-", dir=dest.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.chmod(tmp, 0o644)  # mkstemp's 0600 would hide it from the cache's other users
        os.replace(tmp, dest)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


class _CacheLock:
    """An exclusive lock on the cache folder (``fcntl.flock``) where the platform has one: one process
    compiles, the others wait and then find its library."""

    def __init__(self, folder: Path):
        self.path, self.f = folder / ".lock", None

    def __enter__(self):
        try:
            import fcntl

            self.f = open(self.path, "a")
            fcntl.flock(self.f, fcntl.LOCK_EX)
        except (ImportError, OSError):  # no flock (Windows) or a read-only cache: the compile then says so
            self.__exit__()
        return self

    def __exit__(self, *exc):
        if self.f is not None:
            self.f.close()  # closing releases the lock
            self.f = None


def _dll_exports(path: str) -> set[str]:
    """The names a PE DLL exports, read by mingw-w64's objdump (a DLL cannot be loaded here to look)."""
    objdump = shutil.which(MINGW.replace("-gcc", "-objdump")) or "objdump"
    done = subprocess.run([objdump, "-p", path], capture_output=True, text=True, timeout=60)
    table = done.stdout.split("[Ordinal/Name Pointer] Table", 1)[-1] if done.returncode == 0 else ""
    return set(re.findall(r"^\s*\[\s*\d+\]\s+(\w+)\s*$", table, re.M))


def _compile_into(dest: Path, target: str = "host") -> None:
    """Compile ``kernels.c`` to a temporary file beside ``dest``, check its exports (in a child process, or
    in the DLL's export table for win64), then move it and its record into place (``KernelError`` with the
    compiler's message if that fails)."""
    win64 = target == "win64"
    cc = (shutil.which(MINGW) or MINGW) if win64 else os.environ.get("CC") or "cc"
    # the same sources give the same DLL bytes: no time stamp, a fixed image base, no debug sections, and
    # the final file name (the DLL's export table names it), in a temporary folder
    reproducible = ["-s", "-Wl,--no-insert-timestamp", "-Wl,--image-base=0x180000000"]
    flags = [*(f for f in CFLAGS if f != "-fPIC"), *reproducible] if win64 else [*CFLAGS]
    folder = tempfile.mkdtemp(prefix=".kernels-", dir=dest.parent)
    tmp = os.path.join(folder, dest.name)
    try:
        done = subprocess.run(
            [cc, *flags, "-o", tmp, str(SOURCE), "-lm"], capture_output=True, text=True, timeout=120
        )
        if done.returncode != 0:
            raise KernelError(f"{cc} failed on {SOURCE}: {done.stderr.strip()[:2000]}")
        if win64:
            missing = sorted(set(SYMBOLS) - _dll_exports(tmp))
            if missing:
                raise KernelError(f"{cc} compiled {SOURCE} into a DLL that lacks {', '.join(missing)}")
        elif sys.executable:
            check = subprocess.run(
                [sys.executable, "-c", _CHECK_SYMBOLS, tmp, *SYMBOLS],
                capture_output=True,
                text=True,
                timeout=60,
            )
            missing = check.stdout.split()
            if check.returncode != 0 or missing:
                why = (
                    f"lacks {', '.join(missing)}"
                    if missing
                    else f"does not load ({check.stderr.strip()[-300:]})"
                )
                raise KernelError(f"{cc} compiled {SOURCE} into a library that {why}")
        with open(tmp, "rb") as f:
            data = f.read()
        record = {
            "library": hashlib.sha256(data).hexdigest(),
            "sources": _sources_sha256(),
            "symbols": list(SYMBOLS),
        }
        os.replace(tmp, dest)
        _write_atomically(record_path(dest), (json.dumps(record, indent=1, sort_keys=True) + "\n").encode())
    except (OSError, subprocess.SubprocessError) as exc:
        raise KernelError(f"cannot compile {SOURCE} with {cc!r}: {exc}") from exc
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _discard(lib: Path) -> None:
    """Remove a library that failed and its record (unlinking: a process that has it loaded keeps it)."""
    for p in (lib, record_path(lib)):
        try:
            p.unlink()
        except FileNotFoundError:
            pass


def compile_library(dest_dir: Path, target: str = "host") -> Path:
    """A verified library in ``dest_dir``: the one there if it matches its record, else compiled now (and a
    bad one replaced, with a warning on stderr). Safe for concurrent processes; ``KernelError`` with the
    reason where no verified library can be had (a bad one is then removed). ``target = "win64"``: the
    Windows DLL, cross-compiled with mingw-w64."""
    dest_dir = Path(dest_dir)
    dest = dest_dir / library_name(target)
    try:
        verify(dest)
        return dest
    except KernelError:
        pass
    try:
        dest_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise KernelError(f"cannot make the kernel cache {dest_dir}: {exc.strerror or exc}") from None
    with _CacheLock(dest_dir):
        bad = None
        if dest.exists():
            try:
                verify(dest)  # another process may have compiled it while this one waited for the lock
                return dest
            except KernelError as exc:
                bad = str(exc)
        try:
            _compile_into(dest, target)
        except KernelError as exc:
            if bad is None:
                raise
            _discard(dest)
            raise KernelError(f"{bad}; removed it, and it cannot be compiled again: {exc}") from None
    if bad is not None:
        print(f"warning: kernel cache: {bad}; compiled it again", file=sys.stderr)
    return dest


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
    return compile_library(_cache_dir())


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
    import _ctypes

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
        if _inside_fmu() or path.parent != _cache_dir():
            raise
        _discard(path)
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
    path = compile_library(_cache_dir().parent / WIN64_TAG, "win64")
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
