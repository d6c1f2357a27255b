"""The exit of a Python host that loaded these FMUs: pythonfmu's binary state released before C's exit handlers.

pythonfmu's binary (0.7.0) keeps its interpreter state in a global ``shared_ptr``. At a process's exit the C
runtime destroys that global among its exit handlers, and the binary's ``__attribute__((destructor))``
(``finalizePythonInterpreter``, in ``_dl_fini``) then resets it again: it releases the freed control block a
second time (valgrind: an invalid read in ``finalizePythonInterpreter``). The binary is never unloaded, so
every copy a process loaded does this at its exit, and a host that extracts each FMU anew for every instance
(fmpy's ``extract``, ``simulate_fmu``) loads many copies. Such a process aborted now and then after its work,
with glibc's ``corrupted double-linked list``.

``release_at_exit`` registers, once per copy, a Python ``atexit`` call of that copy's exported
``finalizePythonInterpreter``. Python runs it in ``Py_FinalizeEx``, before the C exit handlers: the state is
released while the global is alive, and both resets at exit find a null pointer. Only in a Python host:
there the state owns no interpreter (``Py_IsInitialized()`` held when it was made) and releasing it joins a
thread that has already finished. In a C host the state owns the interpreter; releasing it from Python
would finalise the interpreter from inside itself, so nothing is registered there.
"""

from __future__ import annotations

import atexit
import ctypes
import os
import sys
from pathlib import Path

#: the copies of the binary whose release is registered (one ``atexit`` call each)
_REGISTERED: set = set()


def _in_python_host() -> bool:
    """The process is the Python interpreter itself (``python``, fmpy, pneucosim, Dask workers), so Python
    was initialised before any FMU was loaded. Where that cannot be told (not Linux, an embedding host, a
    frozen program), False: nothing is registered."""
    if not sys.platform.startswith("linux") or not sys.executable:
        return False
    try:
        return os.path.realpath("/proc/self/exe") == os.path.realpath(sys.executable)
    except OSError:
        return False


def release_at_exit(resources, model: str) -> None:
    """Register the release of the binary copy that serves the FMU extracted above ``resources`` (its
    ``binaries/linux64/<model>.so``, loaded already), once per copy and only in a Python host."""
    if not resources or not _in_python_host():
        return
    binary = Path(resources).parent / "binaries" / "linux64" / f"{model}.so"
    key = os.path.realpath(binary)
    if key in _REGISTERED:
        return
    try:  # the copy this process has loaded, never a fresh one (RTLD_NOLOAD)
        lib = ctypes.CDLL(str(binary), mode=os.RTLD_NOLOAD | os.RTLD_LAZY)
        release = lib.finalizePythonInterpreter
    except (OSError, AttributeError):  # not loaded so (the build's own import), or no such export
        return
    release.restype, release.argtypes = None, []
    _REGISTERED.add(key)
    atexit.register(release)
