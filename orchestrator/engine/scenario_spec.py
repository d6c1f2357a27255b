"""The scenario as the engine holds it (``Scenario``): its fields, their defaults and the file's keys they are
read from, and its checks as a whole (values in range, timing, the algorithm's compatibility rules).
``scenario_file`` reads a file's tables into one, ``scenario.load`` a file; ``scenario`` describes the format."""

from __future__ import annotations

import math
from dataclasses import MISSING, dataclass, field, fields
from pathlib import Path

from . import algorithms
from .adaptive import AdaptiveJacobi
from .errors import ScenarioError

ALGORITHMS = tuple(algorithms.ALGORITHMS)
EXTRAPOLATIONS = ("zoh", "linear", "quadratic")
ADAPTIVE_KEYS = AdaptiveJacobi.OPTIONS  #: the adaptive step's options (the algorithm owns them)
INITIAL_EXCHANGE = ("iterate", "single-pass")
EXCHANGES = ("simultaneous", "connection-order")
TIME_GRIDS = ("nanoseconds", "products")


def _key(toml: str, default=MISSING, *, factory=MISSING):
    """A field read from the scenario file's key ``toml`` (``"section.key"``): the file's allowed keys are
    derived from these, so the parser and the dataclass cannot drift apart."""
    return field(default=default, default_factory=factory, metadata={"toml": toml})


@dataclass(frozen=True)
class Scenario:
    """A validated scenario. Times in s. Constructing one validates it (``with_changes`` too): an invalid
    scenario cannot exist, whichever way it was made."""

    path: Path
    name: str = _key("name")
    description: str = _key("description")
    system: Path = _key("system")
    start_time: float = _key("experiment.start_time", 0.0)
    stop_time: float = _key("experiment.stop_time", 10.0)
    step: float = _key("master.step", 1e-3)
    algorithm: str = _key("master.algorithm", "jacobi")
    #: "iterate" until feedthrough settles, or one "single-pass"
    initial_exchange: str = _key("master.initial_exchange", "iterate")
    #: Jacobi: all outputs read, then all inputs set; or "connection-order"
    exchange: str = _key("master.exchange", "simultaneous")
    #: t_n from integer nanoseconds, or "products" t0 + n*h (as fmpy counts)
    time_grid: str = _key("master.time", "nanoseconds")
    #: inputs from the last 1, 2 or 3 communication points: zoh, linear, quadratic
    extrapolation: str = _key("master.extrapolation", "zoh")
    #: "component.input" -> extrapolation, overriding the global
    extrapolate: dict = _key("master.extrapolate", factory=dict)
    #: component -> steps every ``rate`` base steps (multi-rate)
    rates: dict = _key("master.rates", factory=dict)
    #: error control of "adaptive"
    adaptive: dict = _key("master.adaptive", factory=lambda: dict(ADAPTIVE_KEYS))
    step_timeout: float = _key("master.step_timeout", 0.0)
    output_interval: float = _key("output.interval", 1e-3)
    #: "component.variable" recorded; None: the file names none, ``scenario.load`` asks the domain (its
    #: ``Domain.record``: the generic one records every output) once it has read the system's FMUs
    record: tuple | None = _key("output.variables", None)
    #: component -> {parameter: value}
    parameters: dict = _key("parameters", factory=dict)
    #: the domain's limit settings (``Domain.limits`` checks them) and ``strict``: limit events are faults
    limits: dict = _key("limits", factory=dict)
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
        from dataclasses import replace

        return replace(self, **changes)

    def problems(self) -> list[str]:
        """Every problem of this scenario as a whole (values in range, timing, compatible master options)."""
        return _value_problems(self) + _timing_problems(self) + _master_problems(self)


def _toml(name: str) -> str:
    return Scenario.__dataclass_fields__[name].metadata["toml"]


def _allowed_keys() -> dict[str, set]:
    """Section -> its allowed keys, from the ``toml`` names of ``Scenario``'s fields."""
    keys: dict[str, set] = {"": set()}
    for f in fields(Scenario):
        toml = f.metadata.get("toml")
        if toml:
            section, _, key = toml.rpartition(".")
            keys.setdefault(section, set()).add(key)
            if section:
                keys[""].add(section)
    return keys


_NUMBERS = (
    ("start_time", "finite"),
    ("stop_time", "positive"),
    ("step", "positive"),
    ("step_timeout", "nonneg"),
    ("output_interval", "positive"),
)
_CHOICES = (
    ("algorithm", ALGORITHMS),
    ("initial_exchange", INITIAL_EXCHANGE),
    ("exchange", EXCHANGES),
    ("time_grid", TIME_GRIDS),
    ("extrapolation", EXTRAPOLATIONS),
)


def _value_problems(sc: Scenario) -> list[str]:
    problems = []
    for name, rule in _NUMBERS:
        v = getattr(sc, name)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            problems.append(f"{_toml(name)} = {v!r}: must be a finite number")
        elif (rule == "positive" and not v > 0) or (rule == "nonneg" and not v >= 0):
            problems.append(f"{_toml(name)} = {v!r}: must be {'> 0' if rule == 'positive' else '>= 0'}")
    for name, allowed in _CHOICES:
        if getattr(sc, name) not in allowed:
            problems.append(f"{_toml(name)} = {getattr(sc, name)!r}: must be one of {', '.join(allowed)}")
    if sc.record is not None and (
        not sc.record or not all(isinstance(v, str) and v.count(".") == 1 for v in sc.record)
    ):
        problems.append(f'output.variables = {sc.record!r}: must be a non-empty list of "component.variable"')
    if not isinstance(sc.limits, dict):
        problems.append(f"limits = {sc.limits!r}: must be a table of settings")
    elif not isinstance(sc.limits.get("strict", False), bool):
        problems.append(f"limits.strict = {sc.limits['strict']!r}: must be true or false")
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
    """``value`` as a float, or None with its problem (named ``where``) appended to ``problems``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        problems.append(f"{where} = {value!r}: must be a number")
        return None
    if not math.isfinite(value):
        problems.append(f"{where} = {value!r}: must be finite")
        return None
    if positive and not value > 0:
        problems.append(f"{where} = {value!r}: must be > 0")
        return None
    if nonneg and not value >= 0:
        problems.append(f"{where} = {value!r}: must be >= 0")
        return None
    return float(value)


def _is_multiple(a: float, b: float) -> bool:
    k = round(a / b)
    return k >= 1 and abs(a - k * b) <= 1e-9 * max(abs(a), 1e-300)
