"""FMU ``ProportionalValve``: dead zone (6), erf saturation (2), flow factor and spool lag (``fmus/models/valve.py``)."""

from ..models import valve
from .slavebase import PneucosimSlave


class ProportionalValve(PneucosimSlave):
    """Proportional valve with an unknown dead zone and input saturation, eq. (2) and (6)."""

    PARAMS = valve.ValveParams
    INPUTS = {
        "u": (0.0, "command voltage from the controller [V]"),
        "P": (101325.0, "absolute bellow pressure [Pa]"),
    }
    OUTPUTS = {
        "mdot": "air mass flow into the bellow [kg/s]",
        "u_applied": "spool voltage after dead zone, saturation and lag [V]",
        "u_dz": "voltage after the dead zone, before saturation [V]",
    }

    FEEDTHROUGH = {"mdot": ("u", "P"), "u_applied": ("u",), "u_dz": ("u",)}

    def _initialize(self, p):
        self._v = 0.0

    def _advance(self, t, dt):
        self._v = valve.advance_spool(self._v, self.u, dt, self.params)

    def _outputs(self, t):
        return valve.outputs(self._v, self.u, self.P, self.params)

    def _state(self):
        return {"v": self._v}

    def _restore(self, state):
        self._v = state["v"]
