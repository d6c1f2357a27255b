"""The adaptive fuzzy output-feedback controller of the paper and its baselines, as pure functions.

A controller is a dynamic system with explicit state::

    state = init(gains)
    u, state = step(state, y, t, dt, gains)
    diag = outputs(state, y, t, gains)

``y`` is the measurement ``(z_s, zdot_s, z_u, zdot_u, x5)`` (``measurement`` forms it from the controller's
inputs); the proposed controller reads only ``y[0]``.
No FMI here: ``fmus/wrappers/adaptive_fuzzy_controller_fmu.py`` wraps this package.
"""

from .core import DIAGNOSTICS, ControllerState, Stepper, advance, init, measurement, outputs, step
from .params import VARIANTS, ControllerGains

__all__ = [
    "DIAGNOSTICS",
    "VARIANTS",
    "ControllerGains",
    "ControllerState",
    "Stepper",
    "advance",
    "init",
    "measurement",
    "outputs",
    "step",
]
