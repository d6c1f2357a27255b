"""The instantiated system (``Cosimulation``): one ``FmuSlave`` per component, bound to the master's output
vector ``Y`` (per slave, the outputs that feed a connection or the recorder), initialised with its
parameters and the initial exchange; and the scenario's algorithm configured over it (``make_algorithm``)."""

from __future__ import annotations

import numpy as np

from .algorithms import ALGORITHMS
from .fmi import FmuSlave
from .scenario import Scenario
from .slave_io import EXTRAPOLATION, SlaveIO
from .system import SystemDescription


class Cosimulation:
    """The instantiated system: slaves with their buffers, ready to be initialised and stepped."""

    def __init__(self, scenario: Scenario, system: SystemDescription, params: dict, record: tuple):
        self.scenario, self.system = scenario, system
        self.slaves: list[FmuSlave] = []
        try:
            for c in system.components:
                self.slaves.append(FmuSlave(c.source, c.name))
        except BaseException:
            self.close()
            raise
        self.params = params
        # layout of Y: per slave, the outputs that feed a connection or the recorder
        used = {c.name: [] for c in system.components}
        for conn in system.connections:
            used[conn.src].append(conn.src_var)
        for var in record:
            comp, name = var.split(".", 1)
            used[comp].append(name)
        slots, offset = {}, 0
        layout = []
        for c in system.components:
            outs = list(dict.fromkeys(used[c.name]))
            layout.append((c.name, outs, offset))
            for i, name in enumerate(outs):
                slots[(c.name, name)] = offset + i
            offset += len(outs)
        self.slots = slots
        self.names = [None] * offset  #: (instance, variable) of each entry of Y
        for key, i in slots.items():
            self.names[i] = key
        self.Y = np.zeros(offset)
        self.io = []
        for slave, (name, outs, off) in zip(self.slaves, layout):
            conns = [k for k in system.connections if k.dst == name]
            io = SlaveIO(
                slave, [k.dst_var for k in conns], [slots[(k.src, k.src_var)] for k in conns], outs, off
            )
            io.bind(self.Y)
            self.io.append(io)

    def initialize(self, algorithm):
        sc = self.scenario
        for s in self.slaves:
            s.setup(sc.start_time, sc.stop_time)
            for k, v in self.params.get(s.name, {}).items():
                s.set_start(k, v)
            s.enter_init()
        if sc.initial_exchange == "single-pass":
            # one pass in signal-flow order in Initialization Mode, nothing after: inputs upstream of a
            # feedback keep their start values for the first step (what fmpy's container FMU does)
            algorithm.initial_exchange(sweeps=1, settle=False)
            for s in self.slaves:
                s.exit_init()
            return
        algorithm.initial_exchange()
        for s in self.slaves:
            s.exit_init()
        algorithm.initial_exchange()

    def close(self):
        for s in self.slaves:
            s.close()


def input_extrapolation(scenario: Scenario, cosim: Cosimulation) -> dict[str, str]:
    """``"component.input"`` -> how the master feeds it over a step, by the kind of signal that feeds it: a
    discrete output (a sample, such as a digital controller's command) is held, since between communication
    points its FMU holds it; a continuous output gets the scenario's ``extrapolation``; ``extrapolate``
    names an input's own choice, whatever feeds it."""
    variables = {s.name: s.variables for s in cosim.slaves}
    chosen = {}
    for k in cosim.system.connections:
        name = f"{k.dst}.{k.dst_var}"
        sampled = variables[k.src][k.src_var].variability == "discrete"
        chosen[name] = scenario.extrapolate.get(name, "zoh" if sampled else scenario.extrapolation)
    return chosen


def make_algorithm(scenario: Scenario, cosim: Cosimulation):
    """The scenario's algorithm over the instantiated system, configured (rates, extrapolation, exchange
    order, time grid): ``(algorithm, output every k steps, rows)``. What may combine with what is each
    algorithm's ``problems``, checked with the scenario."""
    chosen = input_extrapolation(scenario, cosim)
    for io in cosim.io:
        io.rate = scenario.rates.get(io.name, 1)
        io.set_extrapolation([EXTRAPOLATION[chosen[f"{io.name}.{v}"]] for v in io.inputs])
    cls = ALGORITHMS[scenario.algorithm]
    algorithm = cls.from_scenario(scenario, cosim.io)
    every, n_rows = cls.output_plan(scenario)
    algorithm.time_grid = scenario.time_grid
    if scenario.exchange == "connection-order":
        by = {io.name: io for io in cosim.io}
        plan = {}
        for k in cosim.system.connections:
            plan.setdefault(k.dst, [])
            if by[k.src] not in plan[k.dst]:
                plan[k.dst].append(by[k.src])
        algorithm.exchange_plan = [(by[d], srcs) for d, srcs in plan.items()]
    return algorithm, every, n_rows
