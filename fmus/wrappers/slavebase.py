"""Shared pythonfmu plumbing for the pneucosim FMUs (the only module here, with the ``*_fmu.py`` scripts,
that knows FMI).

A subclass names its parameter dataclass, its inputs and outputs, and three methods over the pure model:
``_initialize(params)``, ``_advance(t, dt)`` and ``_outputs(t)``. The base class

- registers every dataclass field as an FMU parameter (Real, Integer or String, description with unit),
  every input (Real, with a start value) and every output (Real, ``initial="exact"``);
- validates the parameters in ``fmi2ExitInitializationMode`` and logs each problem at error level;
- refuses NaN or infinite inputs in ``fmi2DoStep`` and logs which one;
- computes outputs lazily from the state and the inputs as last set, so outputs of direct-feedthrough
  components react to ``fmi2SetReal`` at the same time instant, as FMI 2.0 CS prescribes;
- captures the complete internal state for ``fmi2GetFMUstate``/``fmi2SetFMUstate`` and serialization.

Physical failures (``StateError``, ``InputError``) end the step with fmi2Discard after an error-level log
line; anything unexpected propagates, which pythonfmu turns into fmi2Fatal.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math

from ..numerics.validation import FAULT_CODES, InputError, ParameterError, StateError
from . import pythonfmu_exit, units

try:  # inside an FMU: the pythonfmu runtime bundled with this very FMU, under its package (see staging.py)
    from ... import _pythonfmu as _runtime
    from ..._pythonfmu.enums import Fmi2Status
except ImportError:  # read from an installed pneucosim, outside any FMU
    import pythonfmu as _runtime
    from pythonfmu.enums import Fmi2Status

DefaultExperiment, Fmi2Slave, Real, Integer, String = (
    _runtime.DefaultExperiment,
    _runtime.Fmi2Slave,
    _runtime.Real,
    _runtime.Integer,
    _runtime.String,
)
Fmi2Causality, Fmi2Initial, Fmi2Variability = (
    _runtime.Fmi2Causality,
    _runtime.Fmi2Initial,
    _runtime.Fmi2Variability,
)


_KIND = {float: Real, int: Integer, str: String}


class PneucosimSlave(Fmi2Slave):
    """Base class of the pneucosim FMUs. Subclasses set ``PARAMS``, ``INPUTS`` and ``OUTPUTS``."""

    #: a fault is logged under its code as the FMI log category (modelDescription's LogCategories), so that a
    #: host can tell faults apart without reading the message
    log_categories = {**Fmi2Slave.log_categories, **FAULT_CODES}

    #: the frozen parameter dataclass
    PARAMS: type = None
    #: input name -> (start value, description with unit)
    INPUTS: dict = {}
    #: output name -> description with unit
    OUTPUTS: dict = {}
    #: output name -> the inputs it depends on directly (written as ModelStructure dependencies, so that a
    #: master can tell algebraic loops from feedback through states); unlisted outputs depend on no input
    FEEDTHROUGH: dict = {}
    #: the outputs are samples, computed at the communication points and held in between (a digital
    #: controller's command): declared ``variability="discrete"``, so that a master holds them over a step
    #: instead of extrapolating a ramp the FMU never produced; else the outputs are continuous
    SAMPLED = False
    #: the compiled kernels' module (``fmus/numerics/native``) where the FMU bundles them, else None
    KERNELS = None
    #: ``(start, stop, step)`` [s] of modelDescription's DefaultExperiment: the paper's 10 s at the
    #: communication step the shipped scenarios use (the FMUs sub-step inside it)
    DEFAULT_EXPERIMENT = (0.0, 10.0, 1e-3)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        pythonfmu_exit.release_at_exit(kwargs.get("resources"), type(self).__name__)
        self.author = "pneucosim"
        self.description = (type(self).__doc__ or "").strip().splitlines()[0]
        start, stop, step = self.DEFAULT_EXPERIMENT
        self.default_experiment = DefaultExperiment(start_time=start, stop_time=stop, step_size=step)
        self.params = None
        self._t = 0.0
        self._dirty = True
        self._names = []
        for f in dataclasses.fields(self.PARAMS):
            kind = _KIND[type(f.default)]
            setattr(self, f.name, f.default)
            self._register(
                kind(
                    f.name,
                    causality=Fmi2Causality.parameter,
                    variability=Fmi2Variability.fixed,
                    description=f.metadata.get("doc", f.name),
                )
            )
        for name, (start, doc) in self.INPUTS.items():
            setattr(self, name, start)
            self._register(Real(name, causality=Fmi2Causality.input, description=doc))
        for name, doc in self.OUTPUTS.items():
            setattr(self, name, 0.0)
            self._register(
                Real(
                    name,
                    causality=Fmi2Causality.output,
                    variability=Fmi2Variability.discrete if self.SAMPLED else Fmi2Variability.continuous,
                    initial=Fmi2Initial.exact,
                    description=doc,
                )
            )
        if self.KERNELS is not None:
            # loaded now, while the files of this FMU are where its module was imported from: a host keeps the
            # module of the first instance, whose extraction folder may be gone when a later one computes
            self.KERNELS.library()
        self._input_names = tuple(self.INPUTS)
        self._output_names = tuple(self.OUTPUTS)
        self._output_vrs = tuple(self._names.index(n) for n in self._output_names)
        self._latest = {}  #: value reference -> output value, computed at the last refresh

    def to_xml(self, model_options=None):
        root = super().to_xml(model_options or {})
        index = {v.name: i + 1 for i, v in enumerate(self.vars.values())}
        for unknown in root.iter("Unknown"):
            name = list(self.vars.values())[int(unknown.get("index")) - 1].name
            deps = self.FEEDTHROUGH.get(name, ())
            unknown.set("dependencies", " ".join(str(index[d]) for d in deps))
        units.add_to(root)  # every Real's unit, from the [unit] of its description, and UnitDefinitions
        return root

    def _register(self, var):
        self.register_variable(var)
        self._names.append(var.name)

    # ---- hooks for subclasses -------------------------------------------------------------------------
    def _initialize(self, params) -> None:
        """Set the internal state from validated parameters (at exitInitializationMode)."""
        raise NotImplementedError

    def _advance(self, t: float, dt: float) -> None:
        """Advance the internal state from ``t`` over ``dt`` with the inputs as set."""
        raise NotImplementedError

    def _outputs(self, t: float) -> list[float]:
        """Output values, in the order of ``OUTPUTS``, from the state and the inputs as set."""
        raise NotImplementedError

    def _state(self) -> dict:
        """The internal state (JSON-serialisable: floats, lists, dicts)."""
        raise NotImplementedError

    def _restore(self, state: dict) -> None:
        raise NotImplementedError

    def _inputs(self) -> list[float]:
        return [getattr(self, n) for n in self._input_names]

    # ---- FMI ------------------------------------------------------------------------------------------
    def exit_initialization_mode(self):
        values = {f.name: getattr(self, f.name) for f in dataclasses.fields(self.PARAMS)}
        try:
            self.params = self.PARAMS(**values)
            if self.KERNELS is not None:  # which path, and so which speed: with logging on, a host sees it
                self.log(f"{self.instance_name}: kernels {self.KERNELS.describe()}", Fmi2Status.ok)
            self._initialize(self.params)
        except ParameterError as exc:
            for problem in exc.problems:
                self.log(
                    f"{self.instance_name}: invalid parameter {problem}",
                    Fmi2Status.error,
                    "invalid_parameter",
                )
            raise
        except (StateError, InputError) as exc:
            self.log(f"{self.instance_name}: {exc}", Fmi2Status.error, exc.code)
            raise
        self._dirty = True

    def setup_experiment(self, start_time, stop_time, tolerance):
        self._t = start_time

    def do_step(self, current_time, step_size):
        u = self._inputs()
        if not math.isfinite(sum(u)):  # one test per step; the loop only when some input may be NaN or inf
            for name, value in zip(self._input_names, u):
                if not math.isfinite(value):
                    self.log(
                        f"{self.instance_name}: input {name} = {value!r} is not finite at t = "
                        f"{current_time:.9g} s",
                        Fmi2Status.error,
                        InputError.code,
                    )
                    return False
        try:
            self._advance(current_time, step_size)
        except (StateError, InputError) as exc:
            self.log(f"{self.instance_name}: {exc}", Fmi2Status.error, exc.code)
            return False
        self._t = current_time + step_size
        self._dirty = True
        return True

    def _refresh(self):
        if self.params is None:
            # Initialization Mode: outputs follow the parameters as set so far, so that a master can
            # exchange consistent initial values before fmi2ExitInitializationMode; invalid parameters
            # leave the start values (exitInitializationMode reports them)
            values = {f.name: getattr(self, f.name) for f in dataclasses.fields(self.PARAMS)}
            try:
                params = self.PARAMS(**values)
                self._initialize(params)
            except (ParameterError, StateError, InputError, TypeError):
                return
            self.params = params
            try:
                outputs = self._outputs(self._t)
            finally:
                self.params = None
            for name, value in zip(self._output_names, outputs):
                setattr(self, name, value)
            return
        self._latest = dict(zip(self._output_vrs, self._outputs(self._t)))
        self._dirty = False

    def get_real(self, vrs):
        if self._dirty:
            self._latest = {}  # Initialization Mode keeps outputs as attributes
            self._refresh()
        latest, names = self._latest, self._names
        return [float(latest[vr]) if vr in latest else float(getattr(self, names[vr])) for vr in vrs]

    def set_real(self, vrs, values):
        names = self._names
        for vr, value in zip(vrs, values):
            setattr(self, names[vr], value)
        self._dirty = True

    def set_integer(self, vrs, values):
        super().set_integer(vrs, values)
        self._dirty = True

    def set_string(self, vrs, values):
        super().set_string(vrs, values)
        self._dirty = True

    def _get_fmu_state(self):
        return {"t": self._t, "inputs": self._inputs(), "model": copy.deepcopy(self._state())}

    def _set_fmu_state(self, state):
        self._t = state["t"]
        for name, value in zip(self._input_names, state["inputs"]):
            setattr(self, name, value)
        self._restore(copy.deepcopy(state["model"]))
        self._dirty = True

    @staticmethod
    def _fmu_state_to_bytes(state):
        return json.dumps(state).encode("utf-8")

    @staticmethod
    def _fmu_state_from_bytes(state):
        return json.loads(state.decode("utf-8"))
