"""Test FMU ``Integrator`` (not one of pneucosim's): ``x += u * h`` per step, the input held."""

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Real


class Integrator(Fmi2Slave):
    """An explicit Euler integrator (test FMU for the engine)."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 0.0
        self.x = 0.0
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("x", causality=Fmi2Causality.output, initial=Fmi2Initial.exact))

    def do_step(self, current_time, step_size):
        self.x += self.u * step_size
        return True


# pythonfmu's loader re-runs this module at every fmi2Instantiate and then drops one reference too many to its
# namespace; one reference per run, held by nothing, keeps the count at or above its holders (fmus/wrappers/staging.py)
import ctypes  # noqa: E402

ctypes.pythonapi.Py_IncRef(ctypes.py_object(globals()))
