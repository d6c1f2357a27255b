"""FMU ``AdaptiveFuzzyController``: the paper's controller and its baselines (the ``controller`` package)."""

import dataclasses

from ... import controller
from ..numerics import native
from .slavebase import PneucosimSlave

#: the nominal car's bellow pressure at rest (docs/model.md): the start value of the input ``P``
P_EQUILIBRIUM = 101325.0 + 550.0 * 9.81 / 0.0047


class AdaptiveFuzzyController(PneucosimSlave):
    """Adaptive fuzzy output-feedback controller (observer, PPF, command filters) and the paper's baselines."""

    KERNELS = native
    #: the command and the diagnostics are computed at the communication points only: samples, held
    SAMPLED = True
    PARAMS = controller.ControllerGains
    INPUTS = {
        "z_s": (0.0, "measured body displacement, the only input of the proposed controller's law [m]"),
        "zdot_s": (0.0, "body velocity: the full-state laws and the end stop [m/s]"),
        "z_u": (0.0, "wheel displacement: the full-state laws and the end stop [m]"),
        "zdot_u": (0.0, "wheel velocity: the full-state laws and the end stop [m/s]"),
        "x5": (0.0, 'the plant\'s x5 (true mass), full-state laws with x5_source = "plant" only [m/s^2]'),
        "P": (P_EQUILIBRIUM, 'absolute bellow pressure, full-state laws (x5_source = "pressure") only [Pa]'),
    }
    OUTPUTS = {
        "u": "valve command voltage [V]",
        "e1": "tracking error e_1 = z_s - x_d [m]",
        "ppf_lower": "PPF lower bound -tau_min*lambda(t) [m]",
        "ppf_upper": "PPF upper bound tau_max*lambda(t) [m]",
        "xhat1": "observer estimate of z_s [m]",
        "xhat2": "observer estimate of zdot_s [m/s]",
        "xhat5": "observer estimate of x5 [m/s^2]",
        "theta2_norm": "|theta_2| [m/s^2]",
        "theta3_norm": "|theta_3| [m/s^3]",
        "thetaG_norm": "|theta_G| [m/(s^3 V)]",
        "ghat": "guarded theta_G^T S_G used in (69) [m/(s^3 V)]",
        "ppf_violations": "sub-steps started outside the PPF bounds (count) [-]",
        "ppf_violation_time": "time outside the PPF bounds [s]",
        "guard_active": "sub-steps with the theta_G guard active (count) [-]",
        "guard_active_time": "time with the theta_G guard active [s]",
    }

    #: the union over the variants (a parameter picks one): the full-state laws read every input, and report
    #: the measured z_s, zdot_s and x5 (from x5 or P) as their "estimates"; the proposed law reads z_s alone
    #: and its estimates are observer states
    FEEDTHROUGH = {
        "u": ("z_s", "zdot_s", "z_u", "zdot_u", "x5", "P"),
        "e1": ("z_s",),
        "xhat1": ("z_s",),
        "xhat2": ("zdot_s",),
        "xhat5": ("x5", "P"),
    }

    def _initialize(self, p):
        self._stepped = False
        self._ctrl = controller.Stepper(
            p, controller.init(p, controller.measurement(self._inputs(), p), self._t)
        )

    def _measurement(self):
        return controller.measurement(self._inputs(), self._ctrl.gains)

    def _advance(self, t, dt):
        y = self._measurement()
        if not self._stepped:  # no time has passed: start from the measurement the master gave us
            self._ctrl.state = controller.init(self.params, y, t)
            self._stepped = True
        self._ctrl.advance(y, t, dt)

    def _outputs(self, t):
        y = self._measurement()
        if not self._stepped:
            self._ctrl.state = controller.init(self._ctrl.gains, y, t)
        return self._ctrl.outputs(y, t)

    def _state(self):
        return {"stepped": self._stepped, "ctrl": dataclasses.asdict(self._ctrl.state)}

    def _restore(self, state):
        self._stepped = state["stepped"]
        c = state["ctrl"]
        self._ctrl.state = controller.ControllerState(**{**c, "x": tuple(c["x"])})
