"""Test FMU ``FaultInjector``: stands in for the valve (input ``P``, output ``mdot``) and misbehaves on purpose
from ``at`` on: ``mode`` = "raise" (exception in do_step), "discard" (returns False), "nan" (NaN output),
"hang" (never returns from do_step), "exit" (ends the whole process, as a crash in native code would), "none"."""

import time

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real, String
from pythonfmu.enums import Fmi2Status


class FaultInjector(Fmi2Slave):
    """Valve stand-in that fails on purpose (test FMU)."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.mode = "none"
        self.at = 0.05
        self.P = 0.0
        self.mdot = 0.0
        self.register_variable(
            String("mode", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
        )
        self.register_variable(
            Real("at", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
        )
        self.register_variable(Real("P", causality=Fmi2Causality.input))
        self.register_variable(Real("mdot", causality=Fmi2Causality.output, initial=Fmi2Initial.exact))

    def do_step(self, current_time, step_size):
        if current_time >= self.at:
            if self.mode == "raise":
                raise RuntimeError("injected failure in do_step")
            if self.mode == "discard":
                self.log("injected discard", Fmi2Status.error)
                return False
            if self.mode == "nan":
                self.mdot = float("nan")
            if self.mode == "exit":
                import os

                os._exit(3)
            if self.mode == "hang":
                while True:
                    time.sleep(0.01)
        return True


# pythonfmu's loader re-runs this module at every fmi2Instantiate and then drops one reference too many to its
# namespace; one reference per run, held by nothing, keeps the count at or above its holders (fmus/wrappers/staging.py)
import ctypes  # noqa: E402

ctypes.pythonapi.Py_IncRef(ctypes.py_object(globals()))
