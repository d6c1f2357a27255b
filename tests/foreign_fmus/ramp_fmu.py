"""Test FMU ``Ramp`` (not one of pneucosim's): output ``y = slope * t``."""

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real


class Ramp(Fmi2Slave):
    """A ramp source (test FMU for the engine)."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.slope = 1.0
        self.y = 0.0
        self.register_variable(
            Real("slope", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable)
        )
        self.register_variable(Real("y", causality=Fmi2Causality.output, initial=Fmi2Initial.exact))

    def do_step(self, current_time, step_size):
        self.y = self.slope * (current_time + step_size)
        return True


# pythonfmu's loader re-runs this module at every fmi2Instantiate and then drops one reference too many to its
# namespace; one reference per run, held by nothing, keeps the count at or above its holders (fmus/wrappers/staging.py)
import ctypes  # noqa: E402

ctypes.pythonapi.Py_IncRef(ctypes.py_object(globals()))
