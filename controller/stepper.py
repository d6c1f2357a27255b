"""``Stepper``: the controller as an object that keeps its state between steps, as an FMU does, on each backend.

``Stepper(gains, state)`` makes the stepper of the backend ``kernels.backend()`` chose (as ``pathlib.Path()``
makes a ``PosixPath`` or a ``WindowsPath``): ``PythonStepper`` over ``PythonKernels``, or ``NativeStepper``,
whose ODE state stays in one C buffer advanced in place, so that a step converts nothing but the measurement.
Both give ``core.advance`` and ``core.outputs``' bits.
"""

from __future__ import annotations

import ctypes

from ..fmus.numerics import native
from .kernels import ControllerState, NativeKernels, PythonKernels, backend
from .params import ControllerGains


class Stepper:
    """The controller's state between steps, on the chosen backend: ``advance(y, t, dt)`` is ``core.advance``
    of the held state from ``t`` over ``dt`` [s] with ``y`` held, ``outputs(y, t)`` is ``core.outputs`` of it
    for measurement ``y`` at ``t``, and ``state`` is the ``ControllerState`` (FMU state, serialization)."""

    def __new__(cls, gains: ControllerGains, state: ControllerState):
        if cls is Stepper:
            cls = _STEPPERS[type(backend())]
        return super().__new__(cls)


class PythonStepper(Stepper):
    """``Stepper`` over ``PythonKernels``: the held ``state`` is the ``ControllerState`` itself."""

    def __init__(self, gains: ControllerGains, state: ControllerState):
        self.gains, self.state, self._kernels = gains, state, PythonKernels()

    def advance(self, y, t: float, dt: float) -> None:
        self.state = self._kernels.advance(self.state, y, t, dt, self.gains)

    def outputs(self, y, t: float) -> list[float]:
        return self._kernels.outputs(self.state, y, t, self.gains)


class NativeStepper(Stepper):
    """``Stepper`` over ``NativeKernels``: the ODE state in a C buffer, the counters beside it; ``state`` is
    built when asked for. A step the kernel cannot finish is redone in Python, which raises with the full
    message, the held state kept."""

    def __init__(self, gains: ControllerGains, state: ControllerState):
        self.gains, kernels = gains, backend()
        self._python = kernels.python
        self._lib, self._code, self._garr, n = kernels.kernel(gains)
        self._n, self._prev, self._y = n, native.doubles([0.0] * n), native.doubles([0.0] * 5)
        self._counts, self._h, self._out = (ctypes.c_long * 2)(), ctypes.c_double(), (ctypes.c_double * 11)()
        self.state = state

    @property
    def state(self) -> ControllerState:
        if self._state is None:
            self._state = ControllerState(tuple(self._x[: self._n]), *self._counters)
        return self._state

    @state.setter
    def state(self, state: ControllerState) -> None:
        if len(state.x) != self._n:
            raise ValueError(f"controller state of {len(state.x)} values; the variant has {self._n}")
        self._state, self._x = state, native.doubles(state.x)
        self._counters = [
            state.ppf_violations,
            state.ppf_violation_time,
            state.guard_active,
            state.guard_active_time,
        ]

    def advance(self, y, t: float, dt: float) -> None:
        n = self._n
        ctypes.memmove(self._prev, self._x, 8 * n)
        self._y[:] = y[:5]
        if self._lib.pnc_controller_advance(
            self._code, self._garr, self._x, self._y, t, dt, self._counts, ctypes.byref(self._h)
        ):
            ctypes.memmove(self._x, self._prev, 8 * n)
            self._state = None
            self.state = self._python.advance(self.state, y, t, dt, self.gains)  # raises with the message
            return
        nv, ng, h, c = self._counts[0], self._counts[1], self._h.value, self._counters
        c[0], c[1], c[2], c[3] = c[0] + nv, c[1] + nv * h, c[2] + ng, c[3] + ng * h
        self._state = None

    def outputs(self, y, t: float) -> list[float]:
        self._y[:] = y[:5]
        self._lib.pnc_controller_outputs(self._code, self._garr, self._x, self._y, t, self._out)
        c = self._counters
        return [*self._out, float(c[0]), c[1], float(c[2]), c[3]]


_STEPPERS = {PythonKernels: PythonStepper, NativeKernels: NativeStepper}
