"""FMU ``RoadProfile``: sine, cosine bump or ISO 8608 random road (``fmus/models/road.py``)."""

from ..models import road
from ..numerics import native
from .slavebase import PneucosimSlave


class RoadProfile(PneucosimSlave):
    """Road height under the tire: the paper's sine, a cosine bump or an ISO 8608 random road."""

    KERNELS = native
    PARAMS = road.RoadParams
    INPUTS = {}
    OUTPUTS = {
        "z_r": "road height under the tire [m]",
        "zdot_r": "rate of the road height [m/s]",
    }

    def _initialize(self, p):
        self._road = road.Road(p)

    def _advance(self, t, dt):
        pass  # the profile is a function of time alone

    def _outputs(self, t):
        return list(self._road(t))

    def _state(self):
        return {}

    def _restore(self, state):
        pass
