"""A pythonfmu binary's interpreter state, released with the one instance that used it (``FmuSlave.close``)."""

from __future__ import annotations


def release_python_state(dll) -> None:
    """Drop a pythonfmu binary's own reference to its interpreter state, once its one instance is freed.

    pythonfmu 0.7.0 keeps that state in a global ``shared_ptr`` of the binary, with a worker thread that
    is joined only when the state is destroyed. Left to the exit, the global is destroyed among the
    process's exit handlers, and the binary's ``__attribute__((destructor))`` then resets it again in
    ``_dl_fini``: a write into the freed control block (valgrind: an invalid read in
    ``finalizePythonInterpreter`` of a block freed by ``__run_exit_handlers``), which aborts a process
    that ran many instances with glibc's ``corrupted double-linked list`` now and then, after its work;
    and until then every instance keeps its worker's 8 MiB stack mapped. Each instance here loads its own
    extracted copy of the binary and never instantiates it again, so its exported
    ``finalizePythonInterpreter`` (that reset) is called now, while the binary's globals are alive: the
    state goes, its worker is joined, and both resets at exit find a null pointer. In a Python host the
    state owns no interpreter (``Py_IsInitialized()`` held when it was made), so nothing else happens."""
    release = getattr(dll, "finalizePythonInterpreter", None)
    if release is not None:
        release.restype = None
        release.argtypes = []
        release()
