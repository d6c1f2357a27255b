"""One FMU instance for the master: safe loading, captured logging, raw FMI 2.0 calls with typed errors.

Loading an FMU runs its code (a pythonfmu FMU runs Python inside this process): load trusted FMUs only.
Before anything is loaded the archive is checked (``archive.check_archive``): no entry may escape the
extraction folder, and it must be an FMI 2.0 Co-Simulation FMU with a binary for this platform.

The hot calls (``fmi2DoStep``, ``fmi2GetReal``, ``fmi2SetReal``) go straight to the ctypes functions that
fmpy prepared, with value-reference and value buffers allocated once; a status above fmi2Warning raises
``CosimError`` naming the instance, the call, the simulation time and the FMU's own log lines.
"""

from __future__ import annotations

import collections
import ctypes
import shutil
import signal
import tempfile
from pathlib import Path

import numpy as np
from fmpy import extract
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2FMUstate,
)

from .archive import check_archive
from .errors import CosimError
from .pythonfmu_state import release_python_state
from .runfolder import extraction_prefix, remove_dead_extractions


class StepTimeout(TimeoutError):
    """Raised by the step watchdog inside the FMU's code."""


STATUS = {0: "fmi2OK", 1: "fmi2Warning", 2: "fmi2Discard", 3: "fmi2Error", 4: "fmi2Fatal", 5: "fmi2Pending"}
LOG_LINES = 200  #: log lines kept per instance for error messages


_LOGS: dict = {}  #: componentEnvironment id -> that instance's log deque
_CODES: dict = {}  #: componentEnvironment id -> the log category of its last error message
_next_env = 0
_cleaned = set()


def _clean_once(root) -> None:
    """Before this process extracts its first FMU there: remove the extraction folders that processes killed
    without a chance to clean up (``kill -9``) left behind; their names carry the dead process's id."""
    if root not in _cleaned:
        _cleaned.add(root)
        remove_dead_extractions(root)


def _dispatch(env, instance, status, category, message):
    log = _LOGS.get(env)
    text = f"{STATUS.get(status, status)}: {message.decode(errors='replace') if message else ''}"
    if log is not None:
        log.append(text)
        if status > 1 and category:  # the FMU's own name for what went wrong (its log category)
            _CODES[env] = category.decode(errors="replace")


def _load_proxy():
    try:
        from fmpy.logging import addLoggerProxy  # guarded: fmpy ships no logger proxy for some platforms

        return addLoggerProxy
    except Exception:  # pragma: no cover - fmpy ships no proxy for this platform
        return None


from fmpy import calloc, free  # noqa: E402

_DISPATCH = fmi2CallbackLoggerTYPE(_dispatch)
_ALLOC = fmi2CallbackAllocateMemoryTYPE(calloc)
_FREE = fmi2CallbackFreeMemoryTYPE(free)
_PROXY = _load_proxy()


class FmuSlave:
    """A loaded, instantiated FMU. Use ``close()`` (always) to terminate and free it."""

    #: instances not yet closed (a test checks that none is left behind)
    live: list = []

    def __init__(self, path: Path, name: str, *, unzip_root: Path | None = None):
        self.path = Path(path)
        self.name = name
        self.md = check_archive(self.path)
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.log = collections.deque(maxlen=LOG_LINES)
        self.time = 0.0
        _clean_once(unzip_root)
        self._dir = Path(tempfile.mkdtemp(prefix=extraction_prefix(name), dir=unzip_root))
        self._instantiated = False
        self._terminated = False
        self._fatal = False
        #: a pythonfmu binary, whose interpreter state is released with its instance (``pythonfmu_state``)
        self._pythonfmu = (self.md.generationTool or "").startswith("PythonFMU")
        try:
            extract(str(self.path), str(self._dir))
            self.fmu = FMU2Slave(
                guid=self.md.guid,
                unzipDirectory=str(self._dir),
                modelIdentifier=self.md.coSimulation.modelIdentifier,
                instanceName=name,
            )
            self._callbacks = self._make_callbacks()
            self.fmu.instantiate(callbacks=self._callbacks, loggingOn=True)
        except Exception as exc:
            shutil.rmtree(self._dir, ignore_errors=True)
            raise CosimError(name, "fmi2Instantiate", 0.0, f"failed ({exc})", list(self.log)) from exc
        self._instantiated = True
        FmuSlave.live.append(self)
        self.c = self.fmu.component
        dll = self.fmu.dll
        self._do_step = dll.fmi2DoStep
        self._get_real = dll.fmi2GetReal
        self._set_real = dll.fmi2SetReal
        self._set_string = dll.fmi2SetString
        self._set_integer = dll.fmi2SetInteger

    def _make_callbacks(self):
        # fmpy's printf-formatting proxy keeps one logger for the whole process, so every instance logs
        # through one dispatcher that routes messages by the componentEnvironment we give each instance
        global _next_env
        _next_env += 1
        self._env = _next_env
        _LOGS[self._env] = self.log
        cb = fmi2CallbackFunctions()
        cb.logger = _DISPATCH
        cb.allocateMemory = _ALLOC
        cb.freeMemory = _FREE
        cb.componentEnvironment = self._env
        if _PROXY is not None:
            _PROXY(ctypes.byref(cb))
        return cb

    # ---- errors -----------------------------------------------------------------------------------------
    def _fail(self, call: str, status: int, time: float | None = None):
        if status == 4:
            self._fatal = True
        errors = [m for m in self.log if not m.startswith("fmi2OK")] or list(self.log)
        code = _CODES.get(getattr(self, "_env", None))
        raise CosimError(
            self.name,
            call,
            self.time if time is None else time,
            STATUS.get(status, str(status)),
            errors[-20:],
            code=None if code is None or code.startswith("logStatus") or code == "logAll" else code,
        )

    def _checked(self, call: str, fn, *args):
        try:
            fn(*args)
        except Exception as exc:
            status = getattr(exc, "status", 3)
            try:
                self._fail(call, status)
            except CosimError as err:
                raise err from exc

    # ---- set-up ------------------------------------------------------------------------------------------
    def vr(self, name: str) -> int:
        return self.variables[name].valueReference

    def setup(self, start: float, stop: float | None):
        self.time = start
        self._checked("fmi2SetupExperiment", self.fmu.setupExperiment, None, start, stop)

    def enter_init(self):
        self._checked("fmi2EnterInitializationMode", self.fmu.enterInitializationMode)

    def exit_init(self):
        self._checked("fmi2ExitInitializationMode", self.fmu.exitInitializationMode)

    def set_start(self, name: str, value):
        """Set a parameter or start value by name, with the FMI type of the variable."""
        var = self.variables[name]
        kind = var.type
        vr = [var.valueReference]
        if kind == "Real":
            self._checked("fmi2SetReal", self.fmu.setReal, vr, [float(value)])
        elif kind in ("Integer", "Enumeration"):
            self._checked("fmi2SetInteger", self.fmu.setInteger, vr, [int(value)])
        elif kind == "Boolean":
            self._checked("fmi2SetBoolean", self.fmu.setBoolean, vr, [bool(value)])
        else:
            self._checked("fmi2SetString", self.fmu.setString, vr, [str(value)])

    # ---- hot path ----------------------------------------------------------------------------------------
    def buffers(self, names) -> tuple:
        """A value-reference array and a float64 buffer for ``names``, with their ctypes pointers."""
        vrs = (ctypes.c_uint * len(names))(*[self.vr(n) for n in names])
        values = np.zeros(len(names))
        return vrs, len(names), values, values.ctypes.data_as(ctypes.POINTER(ctypes.c_double))

    def get_real(self, vrs, n, values, ptr):
        if n:
            status = self._get_real(self.c, vrs, n, ptr)
            if status > 1:
                self._fail("fmi2GetReal", status)

    def set_real(self, vrs, n, values, ptr):
        if n:
            status = self._set_real(self.c, vrs, n, ptr)
            if status > 1:
                self._fail("fmi2SetReal", status)

    def do_step(self, t: float, h: float):
        self.time = t
        if self.timeout:
            status = self._timed_step(t, h)
        else:
            status = self._do_step(self.c, t, h, 1)
        if status > 1:
            self._fail("fmi2DoStep", status, t)
        self.time = t + h

    #: wall-clock limit of one fmi2DoStep [s], 0 = none (the scenario's ``master.step_timeout``)
    timeout = 0.0

    def _timed_step(self, t: float, h: float) -> int:
        """fmi2DoStep under a SIGALRM watchdog: the handler raises inside whatever Python code runs (a
        pythonfmu FMU's ``do_step`` included, which turns it into fmi2Fatal)."""
        fired = []

        def alarm(signum, frame):
            fired.append(True)
            raise StepTimeout(f"fmi2DoStep exceeded {self.timeout:g} s")

        old = signal.signal(signal.SIGALRM, alarm)
        signal.setitimer(signal.ITIMER_REAL, self.timeout)
        try:
            status = self._do_step(self.c, t, h, 1)
        except StepTimeout:
            status = 4
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0.0)
            signal.signal(signal.SIGALRM, old)
        if fired:
            self._fatal = True
            raise CosimError(
                self.name,
                "fmi2DoStep",
                t,
                f"timeout: no return within {self.timeout:g} s of wall time (master.step_timeout)",
                list(self.log)[-5:],
                code="step_timeout",
            )
        return status

    # ---- state ---------------------------------------------------------------------------------------------
    def get_state(self) -> fmi2FMUstate:
        state = fmi2FMUstate()
        self._checked("fmi2GetFMUstate", self.fmu.fmi2GetFMUstate, self.c, ctypes.byref(state))
        return state

    def set_state(self, state: fmi2FMUstate):
        self._checked("fmi2SetFMUstate", self.fmu.fmi2SetFMUstate, self.c, state)

    def free_state(self, state: fmi2FMUstate):
        self._checked("fmi2FreeFMUstate", self.fmu.fmi2FreeFMUstate, self.c, ctypes.byref(state))

    # ---- tear-down -----------------------------------------------------------------------------------------
    def close(self):
        """Terminate (unless fatal) and free the instance, then remove the extracted files. Idempotent."""
        try:
            if self._instantiated and not self._terminated and not self._fatal:
                self._terminated = True
                try:
                    self.fmu.terminate()
                except Exception:
                    pass
            if self._instantiated and self._fatal:
                # FMI 2.0 allows no call at all after fmi2Fatal, fmi2FreeInstance included (freeing a
                # pythonfmu instance that raised can crash the process): the instance is abandoned
                self._instantiated = False
            if self._instantiated:
                self._instantiated = False
                # free the instance; the shared library stays loaded (a pythonfmu binary cannot be unloaded:
                # its C++ unique symbols make dlclose a no-op), so its state is released here instead
                self.fmu.fmi2FreeInstance(self.c)
                if self._pythonfmu:
                    release_python_state(self.fmu.dll)
        finally:
            shutil.rmtree(self._dir, ignore_errors=True)
            _LOGS.pop(getattr(self, "_env", None), None)
            _CODES.pop(getattr(self, "_env", None), None)
            if self in FmuSlave.live:
                FmuSlave.live.remove(self)
