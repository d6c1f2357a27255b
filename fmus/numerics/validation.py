"""Parameter validation shared by every component's frozen dataclass.

Each check names the field, its value and what is allowed, so that an FMU log line or a scenario error can
quote it unchanged. A dataclass collects every problem before raising (like ``fmpy.validation``).
"""

from __future__ import annotations

import dataclasses
import math


class ParameterError(ValueError):  # code: "invalid_parameter"
    """One or more parameters are outside their allowed range.

    Attributes
    ----------
    problems : list of str
        One message per offending field: ``"<owner>.<field> = <value>: <what is allowed>"``.
    """

    def __init__(self, problems: list[str]):
        self.problems = list(problems)
        super().__init__("; ".join(self.problems))


class StateError(ArithmeticError):
    """A physical state left the domain where the model holds (collapsed bellow, pressure out of range).

    ``code`` names the fault for machines: the FMU logs the message under it as its FMI log category."""

    def __init__(self, message: str, code: str = "state_out_of_domain"):
        super().__init__(message)
        self.code = code


class InputError(ValueError):
    """An input signal was not finite."""

    code = "non_finite_input"


#: the fault codes of pneucosim's FMUs (their FMI log categories) -> what they mean
FAULT_CODES = {
    "invalid_parameter": "a parameter outside its allowed range (at initialization)",
    "non_finite_input": "an input that is NaN or infinite",
    "bellow_collapse": "the bellow height L reached zero or below",
    "pressure_out_of_range": "the bellow pressure left (0, inf)",
    "non_finite_state": "a state of the plant became NaN or infinite",
    "controller_diverged": "a state of the controller became NaN or infinite",
    "state_out_of_domain": "a state left the domain where the model holds",
}


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def check_fields(obj, rules: dict[str, tuple]) -> None:
    """Validate the fields of a dataclass instance and raise one ``ParameterError`` listing every problem.

    Parameters
    ----------
    obj : dataclass instance
    rules : dict
        ``field -> (kind, *args)`` with kind one of ``"pos"`` (finite, > 0), ``"nonneg"`` (finite, >= 0),
        ``"finite"``, ``"range"`` (lo, hi, inclusive finite bounds), ``"open"`` (lo, hi exclusive) or
        ``"choice"`` (allowed values). Fields without a rule must still be finite numbers if numeric.
    """
    owner = type(obj).__name__
    problems = []
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        rule = rules.get(f.name)
        if rule is not None and rule[0] == "choice":
            if value not in rule[1]:
                allowed = ", ".join(repr(v) for v in rule[1])
                problems.append(f"{owner}.{f.name} = {value!r}: must be one of {allowed}")
            continue
        if not _is_number(value):
            if rule is not None:
                problems.append(f"{owner}.{f.name} = {value!r}: must be a number")
            continue
        if not math.isfinite(value):
            problems.append(f"{owner}.{f.name} = {value!r}: must be finite")
            continue
        if rule is None:
            continue
        kind = rule[0]
        if kind == "pos" and not value > 0:
            problems.append(f"{owner}.{f.name} = {value!r}: must be > 0")
        elif kind == "nonneg" and not value >= 0:
            problems.append(f"{owner}.{f.name} = {value!r}: must be >= 0")
        elif kind == "range" and not rule[1] <= value <= rule[2]:
            problems.append(f"{owner}.{f.name} = {value!r}: must be in [{rule[1]}, {rule[2]}]")
        elif kind == "open" and not rule[1] < value < rule[2]:
            problems.append(f"{owner}.{f.name} = {value!r}: must be in ({rule[1]}, {rule[2]})")
    if problems:
        raise ParameterError(problems)


def require(problems: list[str], condition: bool, message: str) -> None:
    """Append ``message`` to ``problems`` unless ``condition`` holds (for checks across fields)."""
    if not condition:
        problems.append(message)


def param(default, doc: str):
    """A dataclass field with its documentation (``"what [unit]"``), used for FMU variable descriptions."""
    return dataclasses.field(default=default, metadata={"doc": doc})
