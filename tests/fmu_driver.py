"""A minimal FMU2Slave driver for tests: instantiate with logging captured, step, get and set by name."""

from __future__ import annotations

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE


class Driven:
    def __init__(self, path, name="inst", start=None):
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.messages = []

        def log(env, inst, status, category, message):
            self.messages.append(message.decode())

        self._cb = fmi2CallbackLoggerTYPE(log)
        callbacks = fmi2CallbackFunctions()
        callbacks.logger = self._cb
        from fmpy.fmi2 import allocateMemory, freeMemory, stepFinished

        callbacks.allocateMemory, callbacks.freeMemory = allocateMemory, freeMemory
        callbacks.stepFinished = stepFinished
        self.fmu = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=extract(str(path)),
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        self.fmu.instantiate(callbacks=callbacks, loggingOn=True)
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        for k, v in (start or {}).items():
            if isinstance(v, str):
                self.fmu.setString([self.vr[k]], [v])
            else:
                self.fmu.setReal([self.vr[k]], [float(v)])

    def init(self):
        self.fmu.exitInitializationMode()

    def set(self, **values):
        self.fmu.setReal([self.vr[k] for k in values], [float(v) for v in values.values()])

    def get(self, *names):
        return self.fmu.getReal([self.vr[n] for n in names])

    def step(self, t, h):
        self.fmu.doStep(t, h)

    def close(self):
        try:
            self.fmu.terminate()
        finally:
            self.fmu.freeInstance()
