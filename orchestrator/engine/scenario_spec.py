"""The scenario as the engine holds it (``Scenario``): its fields, their defaults and the file's keys they are
read from, and its checks as a whole (values in range, timing, the algorithm's compatibility rules).
``scenario_file`` reads a file's tables into one, ``scenario.load`` a file; ``scenario`` describes the format."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

from . import algorithms
from .adaptive import AdaptiveJacobi
from .errors import ScenarioError
from .toml_file import boolean, file_keys, finite, key, one_of, rule_problems
from .toml_file import nonneg as _nonneg
from .toml_file import positive as _positive

ALGORITHMS = tuple(algorithms.ALGORITHMS)
EXTRAPOLATIONS = ("zoh", "linear", "quadratic")
ADAPTIVE_KEYS = AdaptiveJacobi.OPTIONS  #: the adaptive step's options (the algorithm owns them)
INITIAL_EXCHANGE = ("iterate", "single-pass")
EXCHANGES = ("simultaneous", "connection-order")
TIME_GRIDS = ("nanoseconds", "products")


@dataclass(frozen=True)
class Scenario:
    """A validated scenario. Times in s. Constructing one validates it (``with_changes`` too): an invalid
    scenario cannot exist, whichever way it was made."""

    path: Path
    name: str = key("name")
    description: str = key("description")
    system: Path = key("system")
    start_time: float = key("experiment.start_time", 0.0, rule=finite())
    stop_time: float = key("experiment.stop_time", 10.0, rule=_positive())
    step: float = key("master.step", 1e-3, rule=_positive())
    algorithm: str = key("master.algorithm", "jacobi", rule=one_of(ALGORITHMS))
    #: "iterate" until feedthrough settles, or one "single-pass"
    initial_exchange: str = key("master.initial_exchange", "iterate", rule=one_of(INITIAL_EXCHANGE))
    #: Jacobi: all outputs read, then all inputs set; or "connection-order"
    exchange: str = key("master.exchange", "simultaneous", rule=one_of(EXCHANGES))
    #: t_n from integer nanoseconds, or "products" t0 + n*h (as fmpy counts)
    time_grid: str = key("master.time", "nanoseconds", rule=one_of(TIME_GRIDS))
    #: inputs from the last 1, 2 or 3 communication points: zoh, linear, quadratic
    extrapolation: str = key("master.extrapolation", "zoh", rule=one_of(EXTRAPOLATIONS))
    #: "component.input" -> extrapolation, overriding the global
    extrapolate: dict = key("master.extrapolate", factory=dict)
    #: component -> steps every ``rate`` base steps (multi-rate)
    rates: dict = key("master.rates", factory=dict)
    #: error control of "adaptive"
    adaptive: dict = key("master.adaptive", factory=lambda: dict(ADAPTIVE_KEYS))
    step_timeout: float = key("master.step_timeout", 0.0, rule=_nonneg())
    output_interval: float = key("output.interval", 1e-3, rule=_positive())
    #: "component.variable" recorded; None: the file names none, ``scenario.load`` asks the domain (its
    #: ``Domain.record``: the generic one records every output) once it has read the system's FMUs
    record: tuple | None = key("output.variables", None)
    #: component -> {parameter: value}
    parameters: dict = key("parameters", factory=dict)
    #: the domain's limit settings (``Domain.limits`` checks them) and ``strict``: limit events are faults
    limits: dict = key("limits", factory=dict)
    #: the file's other tables, as they are: section -> table, for the studies that read them (``[regress]``);
    #: the domain checks them (``Domain.STUDIES``), the engine reads none
    studies: dict = field(default_factory=dict)

    def __post_init__(self):
        problems = self.problems()
        if problems:
            raise ScenarioError(self.path, problems)

    @property
    def n_steps(self) -> int:
        return round((self.stop_time - self.start_time) / self.step)

    @property
    def strict(self) -> bool:
        """Limit events are faults: the run fails on them (``[limits] strict = true``)."""
        return self.limits.get("strict", False) is True

    def with_changes(self, **changes) -> Scenario:
        """A copy with ``changes``, validated like a file."""
        return replace(self, **changes)

    def with_merged(self, **changes) -> Scenario:
        """``with_changes``, where ``parameters`` is merged per component into the scenario's and ``limits``
        into its ``[limits]`` (the rest replaces): a change that names one parameter changes that one."""
        if "parameters" in changes:
            merged = {c: dict(v) for c, v in self.parameters.items()}
            for component, values in changes["parameters"].items():
                if not isinstance(values, dict):
                    raise ScenarioError(
                        self.path, [f"parameters[{component!r}] = {values!r}: must be a dict"]
                    )
                merged.setdefault(component, {}).update(values)
            changes = {**changes, "parameters": merged}
        if isinstance(changes.get("limits"), dict):
            changes = {**changes, "limits": {**self.limits, **changes["limits"]}}
        return self.with_changes(**changes)

    def problems(self) -> list[str]:
        """Every problem of this scenario as a whole (values in range, timing, compatible master options)."""
        return _value_problems(self) + _timing_problems(self) + _master_problems(self)


def _allowed_keys() -> dict[str, set]:
    """Section -> its allowed keys, from the ``toml`` names of ``Scenario``'s fields."""
    keys: dict[str, set] = {"": set()}
    for toml in sorted(file_keys(Scenario)):
        section, _, name = toml.rpartition(".")
        keys.setdefault(section, set()).add(name)
        if section:
            keys[""].add(section)
    return keys


def _value_problems(sc: Scenario) -> list[str]:
    """The fields' own rules (declared with each field: ``key(..., rule=...)``) and the shapes of the rest."""
    problems = rule_problems(sc)
    if sc.record is not None and (
        not sc.record or not all(isinstance(v, str) and v.count(".") == 1 for v in sc.record)
    ):
        problems.append(f'output.variables = {sc.record!r}: must be a non-empty list of "component.variable"')
    if not isinstance(sc.limits, dict):
        problems.append(f"limits = {sc.limits!r}: must be a table of settings")
    elif (p := boolean().problem("limits.strict", sc.limits.get("strict", False))) is not None:
        problems.append(p)
    return problems


def _timing_problems(sc: Scenario) -> list[str]:
    numbers = (sc.start_time, sc.stop_time, sc.step, sc.output_interval)
    if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in numbers):
        return []  # reported by _value_problems
    if not (sc.step > 0 and sc.output_interval > 0):
        return []
    problems = []
    start, stop, step = sc.start_time, sc.stop_time, sc.step
    if stop <= start:
        problems.append(f"experiment.stop_time = {stop!r}: must exceed start_time = {start!r}")
    elif not _is_multiple(stop - start, step):
        problems.append(
            f"master.step = {step!r}: must divide stop_time - start_time = {stop - start!r} into whole steps"
        )
    ns = step * 1e9
    if round(ns) < 1 or abs(ns - round(ns)) > 1e-12 * ns + 1e-9:
        # the master counts time in integer nanoseconds: a smaller step never advances it, another one ends short
        problems.append(f"master.step = {step!r}: must be a whole number of nanoseconds (at least 1e-9 s)")
    if not _is_multiple(sc.output_interval, step):
        problems.append(
            f"output.interval = {sc.output_interval!r}: must be a whole multiple of master.step = {step!r}"
        )
    elif stop > start and sc.output_interval > stop - start:
        problems.append(
            f"output.interval = {sc.output_interval!r}: must not exceed stop_time - start_time = {stop - start!r}"
        )
    for k, v in sc.rates.items():
        if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= 10**6:
            problems.append(f"master.rates.{k} = {v!r}: must be an integer >= 1 (steps of master.step)")
        elif stop > start and (round((stop - start) / step) % v) != 0:
            problems.append(
                f"master.rates.{k} = {v!r}: must divide the number of steps {round((stop - start) / step)}"
            )
    return problems


def _master_problems(sc: Scenario) -> list[str]:
    """The compatibility rules of the master's options: the chosen algorithm's (``algorithms.py``)."""
    cls = algorithms.ALGORITHMS.get(sc.algorithm)
    return cls.problems(sc) if cls is not None else []


def number(problems, where, value, *, positive=False, nonneg=False):
    """``value`` as a float, or None with its problem (named ``where``) appended to ``problems``: the rule
    of a number in a table the fields do not declare one by one (``master.adaptive``, a study's)."""
    rule = _positive() if positive else _nonneg() if nonneg else finite()
    problem = rule.problem(where, value)
    if problem is not None:
        problems.append(problem)
        return None
    return float(value)


def _is_multiple(a: float, b: float) -> bool:
    k = round(a / b)
    return k >= 1 and abs(a - k * b) <= 1e-9 * max(abs(a), 1e-300)
