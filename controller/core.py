"""``init`` / ``step`` / ``outputs`` over every variant: the controller as a dynamic system with explicit state.

The variant is an object (``variants.py``: its state, command, derivatives and counted events); nothing here
switches on its name.

``step`` integrates the variant's ODE over ``dt`` with classical RK4 sub-steps of at most
``gains.max_internal_step``, the measurement held (zero-order hold, as a sampled controller sees it).
PPF-bound violations and the ``theta_G`` guard are evaluated at the start of every sub-step and counted,
never hidden.

``advance``, ``outputs`` and ``continuous`` run in the compiled kernels (``fmus/native``) where they load
and in the Python below otherwise: the same bits either way. Where the kernel reports a failure (a
non-finite state), the step is redone in Python, which raises with the full message.
"""

from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass

from ..fmus import native
from ..fmus.integrators import substeps
from ..fmus.validation import StateError
from . import ppf, variants
from .params import VARIANTS, ControllerGains

#: names of ``outputs(...)``, in order
DIAGNOSTICS = (
    "u",
    "e1",
    "ppf_lower",
    "ppf_upper",
    "xhat1",
    "xhat2",
    "xhat5",
    "theta2_norm",
    "theta3_norm",
    "thetaG_norm",
    "ghat",
    "ppf_violations",
    "ppf_violation_time",
    "guard_active",
    "guard_active_time",
)


@dataclass(frozen=True)
class ControllerState:
    """Complete controller state: the ODE vector and the event counters."""

    x: tuple  #: flat ODE state of the variant (empty for the static laws)
    ppf_violations: int = 0  #: sub-steps that started with e_1 outside the PPF bounds (40)
    ppf_violation_time: float = 0.0  #: time spent outside the PPF bounds [s]
    guard_active: int = 0  #: sub-steps that started with theta_G^T S_G below its guard
    guard_active_time: float = 0.0  #: time with the guard active [s]


_KERNELS: dict = {}


def kernel(g: ControllerGains):
    """``(library, variant code, gains array, number of states)`` for ``g``, or None for the Python path."""
    lib = native.library()
    entry = _KERNELS.get(id(g))
    if entry is not None and entry[0] is g and entry[1] is lib:
        return entry[2]
    k = None
    garr = native.params_array(g, "gains", lambda g: (g.g3_nominal, g.ppf_offset, g.x5_from_pressure))
    if garr is not None:
        k = (lib, VARIANTS.index(g.variant), garr, variants.of(g).n_states)
    if len(_KERNELS) > 64:
        _KERNELS.clear()
    _KERNELS[id(g)] = (g, lib, k)  # the entry keeps g alive: its id is not reused while it is cached
    return k


def _fits(k, x, y) -> bool:
    """The state and measurement have the lengths the kernel reads (else Python, which says what is wrong)."""
    return len(x) == k[3] and len(y) >= 5


def _advance_native(k, state: ControllerState, y, t: float, dt: float):
    lib, code, garr, n = k
    if not _fits(k, state.x, y):
        return None
    x = native.doubles(state.x)
    counts, h = (ctypes.c_long * 2)(), ctypes.c_double()
    if lib.pnc_controller_advance(code, garr, x, native.doubles(y), t, dt, counts, ctypes.byref(h)):
        return None
    nv, ng, h = counts[0], counts[1], h.value
    return ControllerState(
        tuple(x[:n]),
        state.ppf_violations + nv,
        state.ppf_violation_time + nv * h,
        state.guard_active + ng,
        state.guard_active_time + ng * h,
    )


def measurement(inputs, g: ControllerGains) -> tuple:
    """The laws' ``y = (z_s, zdot_s, z_u, zdot_u, x5)`` from the controller's inputs
    ``(z_s, zdot_s, z_u, zdot_u, x5, P)``: ``x5`` formed from the bellow pressure ``P`` with the nominal mass
    (``x5_source = "pressure"``, the design model's knowledge) or the plant's own (``"plant"``: the true mass)."""
    if g.x5_source == "pressure":
        x5 = (inputs[5] - g.P_atm) * g.A_as / g.m_s0
    else:
        x5 = inputs[4]
    return (inputs[0], inputs[1], inputs[2], inputs[3], x5)


def init(gains: ControllerGains, y=(0.0, 0.0, 0.0, 0.0, 0.0), t: float = 0.0) -> ControllerState:
    """Initial state for the first measurement ``y`` at time ``t`` (observer at ``(y_1, 0, 0)``, filters at
    ``alpha(0)``, ``theta_G`` at the nominal ``g_3``)."""
    return ControllerState(tuple(variants.of(gains).initial_state(y, t, gains)))


def continuous(x, y, t: float, g: ControllerGains):
    """The controller as a continuous-time system: ``(u, dx/dt)`` for ODE state ``x`` and measurement ``y``.

    Used by the monolithic reference, which integrates it together with the plant; ``step`` integrates the
    same derivatives with ``y`` held.
    """
    k = kernel(g)
    if k is not None and _fits(k, x, y):
        lib, code, garr, n = k
        u, dx = ctypes.c_double(), (ctypes.c_double * max(1, n))()
        lib.pnc_controller_continuous(
            code, garr, native.doubles(x), native.doubles(y), t, ctypes.byref(u), dx
        )
        return u.value, dx[:n]
    return variants.of(g).continuous(x, y, t, g)


def advance(state: ControllerState, y, t: float, dt: float, gains: ControllerGains) -> ControllerState:
    """Advance the controller from ``t`` over ``dt`` with ``y`` held (RK4 sub-steps); the new state."""
    k = kernel(gains)
    if k is not None:
        new = _advance_native(k, state, y, t, dt)
        if new is not None:
            return new
    n = substeps(dt, gains.max_internal_step)
    h = dt / n
    variant = variants.of(gains)
    x = state.x
    nv = ng = 0
    for i in range(n):
        x, violated, guarded = variant.substep(x, y, t + i * h, h, gains)
        nv += violated
        ng += guarded
    new = ControllerState(
        tuple(x),
        state.ppf_violations + nv,
        state.ppf_violation_time + nv * h,
        state.guard_active + ng,
        state.guard_active_time + ng * h,
    )
    for value in new.x:
        if not math.isfinite(value):
            raise StateError(
                f"controller state became non-finite at t = {t + dt:.9g} s", "controller_diverged"
            )
    return new


def flags(state: ControllerState, y, t: float, g: ControllerGains) -> tuple[bool, bool]:
    """``(PPF bound broken, theta_G guard active)`` at one instant: what ``advance`` counts per sub-step."""
    k = kernel(g)
    if k is not None and _fits(k, state.x, y):
        lib, code, garr, _ = k
        out = (ctypes.c_int * 2)()
        lib.pnc_controller_flags(code, garr, native.doubles(state.x), native.doubles(y), t, out)
        return bool(out[0]), bool(out[1])
    _, violated, guarded, _ = variants.of(g).command(state.x, y, t, g)
    return bool(violated), bool(guarded)


def step(state: ControllerState, y, t: float, dt: float, gains: ControllerGains):
    """Advance the controller from ``t`` over ``dt`` with ``y`` held; return ``(u(t + dt), new_state)``."""
    new = advance(state, y, t, dt, gains)
    if kernel(gains) is not None:
        return outputs(new, y, t + dt, gains)[0], new
    return variants.of(gains).command(new.x, y, t + dt, gains)[0], new


def outputs(state: ControllerState, y, t: float, g: ControllerGains) -> list[float]:
    """Diagnostics in the order of ``DIAGNOSTICS`` at time ``t`` for measurement ``y``."""
    k = kernel(g)
    if k is not None and _fits(k, state.x, y):
        lib, code, garr, _ = k
        out = (ctypes.c_double * 11)()
        lib.pnc_controller_outputs(code, garr, native.doubles(state.x), native.doubles(y), t, out)
        return [
            *out,
            float(state.ppf_violations),
            state.ppf_violation_time,
            float(state.guard_active),
            state.guard_active_time,
        ]
    variant = variants.of(g)
    u, _, _, law = variant.command(state.x, y, t, g)
    lam = ppf.bound(t, g.lambda_0, g.lambda_inf, g.gamma)[0]
    xh, norms, ghat = variant.diagnostics(state.x, y, law)
    return [
        u,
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


class Stepper:
    """The controller as an object that keeps its state between steps, as an FMU does.

    ``advance`` and ``outputs`` are the functions above, with the same bits; where the compiled kernel
    loads, the ODE state stays in one C buffer advanced in place, so that a step converts nothing but the
    measurement. ``state`` is the ``ControllerState`` (built when asked for: FMU state, serialization).
    """

    def __init__(self, gains: ControllerGains, state: ControllerState):
        self.gains = gains
        self._k = kernel(gains)
        if self._k is not None:
            n = self._k[3]
            self._prev, self._y = native.doubles([0.0] * n), native.doubles([0.0] * 5)
            self._counts, self._h, self._out = (
                (ctypes.c_long * 2)(),
                ctypes.c_double(),
                (ctypes.c_double * 11)(),
            )
        self.state = state

    @property
    def state(self) -> ControllerState:
        if self._state is None:
            n = self._k[3]
            self._state = ControllerState(tuple(self._x[:n]), *self._counters)
        return self._state

    @state.setter
    def state(self, state: ControllerState) -> None:
        self._state = state
        if self._k is not None and len(state.x) != self._k[3]:
            raise ValueError(f"controller state of {len(state.x)} values; the variant has {self._k[3]}")
        if self._k is not None:
            self._x = native.doubles(state.x)
            self._counters = [
                state.ppf_violations,
                state.ppf_violation_time,
                state.guard_active,
                state.guard_active_time,
            ]

    def advance(self, y, t: float, dt: float) -> None:
        """``advance`` of the held state from ``t`` over ``dt`` with ``y`` held."""
        if self._k is None:
            self._state = advance(self._state, y, t, dt, self.gains)
            return
        lib, code, garr, n = self._k
        ctypes.memmove(self._prev, self._x, 8 * n)
        self._y[:] = y[:5]
        if lib.pnc_controller_advance(
            code, garr, self._x, self._y, t, dt, self._counts, ctypes.byref(self._h)
        ):
            ctypes.memmove(self._x, self._prev, 8 * n)
            self._state = None
            self.state = advance(self.state, y, t, dt, self.gains)  # raises with the full message
            return
        nv, ng, h, c = self._counts[0], self._counts[1], self._h.value, self._counters
        c[0], c[1], c[2], c[3] = c[0] + nv, c[1] + nv * h, c[2] + ng, c[3] + ng * h
        self._state = None

    def outputs(self, y, t: float) -> list[float]:
        """``outputs`` of the held state for measurement ``y`` at ``t``."""
        if self._k is None:
            return outputs(self._state, y, t, self.gains)
        lib, code, garr, _ = self._k
        self._y[:] = y[:5]
        lib.pnc_controller_outputs(code, garr, self._x, self._y, t, self._out)
        c = self._counters
        return [*self._out, float(c[0]), c[1], float(c[2]), c[3]]
