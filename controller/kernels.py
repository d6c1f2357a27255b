"""The controller's two backends behind the same calls: ``PythonKernels``, the specification (``variants.py``),
and ``NativeKernels``, the compiled ``fmus/numerics/native/kernels.c`` (the same bits); ``stepper.py`` holds each one's
``Stepper``.

``backend()`` is the one ``fmus.numerics.native.backend`` chose for this process, once; ``core`` calls it and never
asks which path it is on. Each Python method names its C twin. Where the kernel reports a failure (a
non-finite state) or cannot take the arguments (a state or measurement of another length), the native
backend hands the call to the Python one, which raises with the full message.
"""

from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass

from ..fmus.numerics import native
from ..fmus.numerics.integrators import substeps
from ..fmus.numerics.validation import StateError
from . import endstop, ppf, variants
from .params import VARIANTS, ControllerGains


@dataclass(frozen=True)
class ControllerState:
    """Complete controller state: the ODE vector and the event counters."""

    x: tuple  #: flat ODE state of the variant (empty for the static laws)
    ppf_violations: int = 0  #: sub-steps that started with e_1 outside the PPF bounds (40)
    ppf_violation_time: float = 0.0  #: time spent outside the PPF bounds [s]
    guard_active: int = 0  #: sub-steps that started with theta_G^T S_G below its guard
    guard_active_time: float = 0.0  #: time with the guard active [s]


def _counted(state: ControllerState, x, nv: int, ng: int, h: float) -> ControllerState:
    """``state`` advanced to ODE state ``x``, ``nv`` and ``ng`` more flagged sub-steps of ``h`` [s] counted."""
    return ControllerState(
        tuple(x),
        state.ppf_violations + nv,
        state.ppf_violation_time + nv * h,
        state.guard_active + ng,
        state.guard_active_time + ng * h,
    )


class PythonKernels:
    """The controller in Python: the specification that the compiled kernels repeat."""

    def kernel(self, g: ControllerGains):
        """No compiled kernel: None (``NativeKernels.kernel``)."""
        return None

    def advance(self, state: ControllerState, y, t: float, dt: float, g: ControllerGains) -> ControllerState:
        """RK4 sub-steps of at most ``g.max_internal_step`` from ``t`` over ``dt`` [s], ``y`` held, the events
        counted per sub-step; ``StateError`` where the state becomes non-finite.

        C twin: ``pnc_controller_advance`` (fmus/numerics/native/kernels.c).
        """
        n = substeps(dt, g.max_internal_step)
        h = dt / n
        variant = variants.of(g)
        x = state.x
        nv = ng = 0
        for i in range(n):
            x, violated, guarded = variant.substep(x, y, t + i * h, h, g)
            nv += violated
            ng += guarded
        new = _counted(state, x, nv, ng, h)
        for value in new.x:
            if not math.isfinite(value):
                raise StateError(
                    f"controller state became non-finite at t = {t + dt:.9g} s", "controller_diverged"
                )
        return new

    def continuous(self, x, y, t: float, g: ControllerGains):
        """``(u, dx/dt)`` for ODE state ``x`` and measurement ``y`` at ``t`` (``u`` after the end-stop supervisor).

        C twin: ``pnc_controller_continuous`` (fmus/numerics/native/kernels.c).
        """
        u, dx = variants.of(g).continuous(x, y, t, g)
        return endstop.supervise(u, y, g), dx

    def flags(self, state: ControllerState, y, t: float, g: ControllerGains) -> tuple[bool, bool]:
        """``(PPF bound broken, theta_G guard active)`` at ``t``.

        C twin: ``pnc_controller_flags`` (fmus/numerics/native/kernels.c).
        """
        _, violated, guarded, _ = variants.of(g).command(state.x, y, t, g)
        return bool(violated), bool(guarded)

    def command(self, state: ControllerState, y, t: float, g: ControllerGains) -> float:
        """The command ``u`` at ``t`` (after the end-stop supervisor): the first of ``outputs``, without the
        diagnostics.

        C twin: ``pnc_controller_outputs`` (fmus/numerics/native/kernels.c), its first output.
        """
        return endstop.supervise(variants.of(g).command(state.x, y, t, g)[0], y, g)

    def outputs(self, state: ControllerState, y, t: float, g: ControllerGains) -> list[float]:
        """The diagnostics in the order of ``core.DIAGNOSTICS`` at ``t`` for measurement ``y``.

        C twin: ``pnc_controller_outputs`` (fmus/numerics/native/kernels.c), the first 11; the counters follow.
        """
        variant = variants.of(g)
        u, _, _, law = variant.command(state.x, y, t, g)
        lam = ppf.bound(t, g.lambda_0, g.lambda_inf, g.gamma)[0]
        xh, norms, ghat = variant.diagnostics(state.x, y, law)
        return [
            endstop.supervise(u, y, g),
            y[0],
            -g.tau_min * lam,
            g.tau_max * lam,
            *xh,
            *norms,
            ghat,
            float(state.ppf_violations),
            state.ppf_violation_time,
            float(state.guard_active),
            state.guard_active_time,
        ]


def _gains_extra(g: ControllerGains) -> tuple:
    """The derived values the C struct ``Gains`` carries after the dataclass fields (``fmus/wrappers/layout.py``)."""
    return (g.g3_nominal, g.ppf_offset, g.x5_from_pressure)


class NativeKernels:
    """The controller in the compiled kernels: ``PythonKernels``' calls, with its bits."""

    def __init__(self, lib):
        self.lib, self.python, self._kernels = lib, PythonKernels(), {}

    def kernel(self, g: ControllerGains):
        """``(library, variant code, gains array, number of states)`` for ``g`` (the reference's closed loop
        calls the library with them); cached per gains object."""
        entry = self._kernels.get(id(g))
        if entry is not None and entry[0] is g:
            return entry[1]
        garr = native.params_array(g, "gains", _gains_extra)
        k = (self.lib, VARIANTS.index(g.variant), garr, variants.of(g).n_states)
        if len(self._kernels) > 64:
            self._kernels.clear()
        self._kernels[id(g)] = (g, k)  # the entry keeps g alive: its id is not reused while it is cached
        return k

    def _takes(self, g: ControllerGains, x, y):
        """``kernel(g)`` where the state and measurement have the lengths the kernel reads, else None (the
        Python backend then says what is wrong)."""
        k = self.kernel(g)
        return k if len(x) == k[3] and len(y) >= 5 else None

    def advance(self, state: ControllerState, y, t: float, dt: float, g: ControllerGains) -> ControllerState:
        k = self._takes(g, state.x, y)
        if k is not None:
            _, code, garr, n = k
            x, counts, h = native.doubles(state.x), (ctypes.c_long * 2)(), ctypes.c_double()
            if not self.lib.pnc_controller_advance(
                code, garr, x, native.doubles(y), t, dt, counts, ctypes.byref(h)
            ):
                return _counted(state, x[:n], counts[0], counts[1], h.value)
        return self.python.advance(state, y, t, dt, g)

    def continuous(self, x, y, t: float, g: ControllerGains):
        k = self._takes(g, x, y)
        if k is None:
            return self.python.continuous(x, y, t, g)
        _, code, garr, n = k
        u, dx = ctypes.c_double(), (ctypes.c_double * max(1, n))()
        self.lib.pnc_controller_continuous(
            code, garr, native.doubles(x), native.doubles(y), t, ctypes.byref(u), dx
        )
        return u.value, dx[:n]

    def flags(self, state: ControllerState, y, t: float, g: ControllerGains) -> tuple[bool, bool]:
        k = self._takes(g, state.x, y)
        if k is None:
            return self.python.flags(state, y, t, g)
        out = (ctypes.c_int * 2)()
        self.lib.pnc_controller_flags(k[1], k[2], native.doubles(state.x), native.doubles(y), t, out)
        return bool(out[0]), bool(out[1])

    def command(self, state: ControllerState, y, t: float, g: ControllerGains) -> float:
        return self.outputs(state, y, t, g)[0]

    def outputs(self, state: ControllerState, y, t: float, g: ControllerGains) -> list[float]:
        k = self._takes(g, state.x, y)
        if k is None:
            return self.python.outputs(state, y, t, g)
        out = (ctypes.c_double * 11)()
        self.lib.pnc_controller_outputs(k[1], k[2], native.doubles(state.x), native.doubles(y), t, out)
        return [
            *out,
            float(state.ppf_violations),
            state.ppf_violation_time,
            float(state.guard_active),
            state.guard_active_time,
        ]


def backend():
    """The controller's backend for this process: ``NativeKernels`` where the kernels load, else
    ``PythonKernels`` (``fmus.numerics.native.backend``: chosen once)."""
    return native.backend(PythonKernels, NativeKernels)
