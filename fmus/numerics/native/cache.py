"""The compiled kernels' library as files: its sources, its name, its record, its cache and its compilation.

Every library comes with its record, ``<library>.json``, written when it was compiled: the SHA-256 of the
library and of the sources and flags it was compiled from, and the symbols it was checked to export. A
library is used only when its bytes and sources match its record (``verify``: checked before it is loaded, so
a truncated or foreign file is never mapped) and it exports every symbol (checked when it is loaded, in
``fmus.numerics.native``). ``compile_library`` compiles a library that is missing or fails again, with a
warning; one that cannot be is removed. The cache is written atomically (a temporary file in the same folder,
then ``os.replace``) under a lock, so concurrent processes neither see a partial library nor compile it twice.

Bundled in an FMU beside ``__init__.py``, which imports it; inside an FMU nothing is compiled.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
SOURCE = HERE / "kernels.c"
#: the parts ``kernels.c`` includes, in its order (one translation unit: ``cc kernels.c`` builds the library)
PARTS = tuple(HERE / f"kernels_{part}.c" for part in ("laws", "controller", "plant", "reference"))
#: every file the library is compiled from (kernels.c includes its parts and the generated layout.h)
SOURCES = (SOURCE, *PARTS, HERE / "layout.h")
#: no fused multiply-add, no reassociation: the C arithmetic is the Python arithmetic
CFLAGS = ("-O2", "-std=c99", "-fPIC", "-shared", "-ffp-contract=off", "-fno-fast-math")
SUFFIX = ".dll" if sys.platform == "win32" else (".dylib" if sys.platform == "darwin" else ".so")

#: what the library exports: every function the loader (``native._load``) declares, with its argument types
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


def cache_dir() -> Path:
    """The user cache's folder of libraries for this platform."""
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
            import fcntl  # here, in the try: Windows has none (the ImportError below)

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


def discard(lib: Path) -> None:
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
            discard(dest)
            raise KernelError(f"{bad}; removed it, and it cannot be compiled again: {exc}") from None
    if bad is not None:
        print(f"warning: kernel cache: {bad}; compiled it again", file=sys.stderr)
    return dest
