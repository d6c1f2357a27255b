"""``init`` / ``step`` / ``outputs`` over every variant: the controller as a dynamic system with explicit state.

The variant is an object (``variants.py``: its state, command, derivatives and counted events); nothing here
switches on its name.

``step`` integrates the variant's ODE over ``dt`` with classical RK4 sub-steps of at most
``gains.max_internal_step``, the measurement held (zero-order hold, as a sampled controller sees it).
PPF-bound violations and the ``theta_G`` guard are evaluated at the start of every sub-step and counted,
never hidden.

``advance``, ``continuous``, ``flags`` and ``outputs`` are the calls of the backend chosen once for the process
(``kernels.py``: the compiled kernels of ``fmus/numerics/native`` where they load, the Python specification
otherwise; the same bits either way); ``Stepper`` (``stepper.py``) is the same on that backend.
"""

from __future__ import annotations

from . import variants
from .kernels import ControllerState, backend
from .params import ControllerGains
from .stepper import Stepper

__all__ = [
    "DIAGNOSTICS",
    "ControllerState",
    "Stepper",
    "advance",
    "continuous",
    "flags",
    "init",
    "kernel",
    "measurement",
    "outputs",
    "step",
]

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


def kernel(g: ControllerGains):
    """``(library, variant code, gains array, number of states)`` for ``g`` on the compiled backend, or None
    on the Python one (the reference's closed loop calls the library's loop right-hand side with them)."""
    return backend().kernel(g)


def continuous(x, y, t: float, g: ControllerGains):
    """The controller as a continuous-time system: ``(u, dx/dt)`` for ODE state ``x`` and measurement ``y``.

    Used by the monolithic reference, which integrates it together with the plant; ``step`` integrates the
    same derivatives with ``y`` held.
    """
    return backend().continuous(x, y, t, g)


def advance(state: ControllerState, y, t: float, dt: float, gains: ControllerGains) -> ControllerState:
    """Advance the controller from ``t`` over ``dt`` with ``y`` held (RK4 sub-steps); the new state."""
    return backend().advance(state, y, t, dt, gains)


def flags(state: ControllerState, y, t: float, g: ControllerGains) -> tuple[bool, bool]:
    """``(PPF bound broken, theta_G guard active)`` at one instant: what ``advance`` counts per sub-step."""
    return backend().flags(state, y, t, g)


def step(state: ControllerState, y, t: float, dt: float, gains: ControllerGains):
    """Advance the controller from ``t`` over ``dt`` with ``y`` held; return ``(u(t + dt), new_state)``."""
    kernels = backend()
    new = kernels.advance(state, y, t, dt, gains)
    return kernels.command(new, y, t + dt, gains), new


def outputs(state: ControllerState, y, t: float, g: ControllerGains) -> list[float]:
    """Diagnostics in the order of ``DIAGNOSTICS`` at time ``t`` for measurement ``y``."""
    return backend().outputs(state, y, t, g)
