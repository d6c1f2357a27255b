"""Test FMU ``BrokenInstantiate``: its instantiation fails (except for pythonfmu's build-time dummy)."""

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Real


class BrokenInstantiate(Fmi2Slave):
    """Fails in fmi2Instantiate (test FMU)."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        if kwargs["instance_name"] != "dummyInstance":
            raise RuntimeError("injected failure in fmi2Instantiate")
        self.P = 0.0
        self.mdot = 0.0
        self.register_variable(Real("P", causality=Fmi2Causality.input))
        self.register_variable(Real("mdot", causality=Fmi2Causality.output, initial=Fmi2Initial.exact))

    def do_step(self, current_time, step_size):
        return True


# pythonfmu's loader re-runs this module at every fmi2Instantiate and then drops one reference too many to its
# namespace; one reference per run, held by nothing, keeps the count at or above its holders (fmus/wrappers/staging.py)
import ctypes  # noqa: E402

ctypes.pythonapi.Py_IncRef(ctypes.py_object(globals()))
