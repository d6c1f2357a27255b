"""FMU ``PneumaticQuarterCar``: the quarter car with the thermodynamic air bellow (``fmus/models/plant.py``)."""

from ..models import plant
from ..numerics import native
from .slavebase import PneucosimSlave


class PneumaticQuarterCar(PneucosimSlave):
    """Quarter car with a thermodynamic air bellow, eq. (11) as read in pneucosim's docs/model.md; RK4 sub-steps."""

    KERNELS = native
    PARAMS = plant.PlantParams
    INPUTS = {
        "mdot": (0.0, "air mass flow into the bellow [kg/s]"),
        "z_r": (0.0, "road height under the tire [m]"),
        "zdot_r": (0.0, "rate of the road height [m/s]"),
    }
    OUTPUTS = {
        "z_s": "body displacement from the static ride height [m]",
        "zdot_s": "body velocity [m/s]",
        "z_u": "wheel displacement from the static ride height [m]",
        "zdot_u": "wheel velocity [m/s]",
        "P": "absolute bellow pressure [Pa]",
        "zddot_s": "body acceleration [m/s^2]",
        "x5": "bellow gauge force per sprung mass (P - P_atm)*A_as/m_s [m/s^2]",
        "F_air": "bellow gauge force on the body [N]",
        "F_t": "dynamic tire force [N]",
        "RSD": "relative suspension deflection (z_s - z_u)/z_M, eq. (23) [-]",
        "RTF": "relative tire force F_t/((m_s + m_u) g), eq. (24) [-]",
        "m_s": "current sprung mass [kg]",
        "L": "bellow height [m]",
    }

    FEEDTHROUGH = {"F_t": ("z_r", "zdot_r"), "RTF": ("z_r", "zdot_r")}

    def _initialize(self, p):
        self._x = plant.initial_state(p)
        plant.check_state(self._t, self._x, p)

    def _advance(self, t, dt):
        self._x = plant.advance(t, self._x, dt, self._inputs(), self.params)

    def _outputs(self, t):
        return plant.outputs(t, self._x, self._inputs(), self.params)

    def _state(self):
        return {"x": self._x}

    def _restore(self, state):
        self._x = state["x"]
