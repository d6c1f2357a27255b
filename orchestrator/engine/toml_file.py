"""The one configuration layer of pneucosim's files (scenario, sweep, tuning): reading a TOML file into a
table, and the rule of each setting, declared once on its dataclass field (``key``).

A field declares its file key (``"master.step"``) and its rule (``Rule``: kind, range, choices); a reader takes
a file's values through those rules (``read_settings``) and the dataclass checks itself by the same rules
(``rule_problems``), so the file, the code that builds the object and the messages cannot drift apart. Every
message names the key, the value and what is allowed; a reader collects every problem of a file before it
raises (``ScenarioError``).
"""

from __future__ import annotations

import math
from dataclasses import MISSING, dataclass, field, fields
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from .errors import ScenarioError


def read(path, what: str) -> dict:
    """The TOML file ``path`` (a ``what``: "scenario file", "sweep file", ...) as a table; a ``ScenarioError``
    naming the file where it cannot be read or is not TOML."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ScenarioError(path, [f"cannot read the {what}: {exc.strerror or exc}"]) from exc
    except UnicodeDecodeError as exc:
        raise ScenarioError(path, [f"not a text file: {exc}"]) from exc
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(path, [f"not valid TOML: {exc}"]) from exc


def peek(path) -> dict | None:
    """The TOML file ``path`` as a table, or None where it cannot be read as one (to tell the kinds apart)."""
    try:
        return read(path, "file")
    except ScenarioError:
        return None


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


@dataclass(frozen=True)
class Rule:
    """What a setting may be: ``kind`` "number" (finite, a float), "integer", "boolean" or "choice"; the bounds
    ``low`` (exclusive where ``above``) and ``high`` (inclusive) of a number or integer; the ``choices``."""

    kind: str
    low: float | None = None
    high: float | None = None
    above: bool = False
    choices: tuple = ()
    unit: str = ""  #: said after the range: " [s]"
    #: a number out of range is told what it must be as a whole ("a finite number in [0, 1]"); a sign rule
    #: (``positive``, ``nonneg``) says only its sign ("> 0"), as the components' parameters do
    whole: bool = True

    def bounds(self) -> str:
        """The allowed range as the messages say it: "> 0", ">= 0", "in [0, 1]", or ""."""
        fmt = (lambda v: f"{v}") if self.kind == "integer" else (lambda v: f"{v:g}")
        if self.low is not None and self.high is not None:
            return f"in [{fmt(self.low)}, {fmt(self.high)}]{self.unit}"
        if self.low is not None:
            return f"{'>' if self.above else '>='} {fmt(self.low)}{self.unit}"
        return f"<= {fmt(self.high)}{self.unit}" if self.high is not None else self.unit.strip()

    def problem(self, where: str, value) -> str | None:
        """Why ``value`` breaks this rule (named ``where``: its key or option), or None."""
        said = f"{where} = {value!r}: must be"
        if self.kind == "boolean":
            return None if isinstance(value, bool) else f"{said} true or false"
        if self.kind == "choice":
            if any(type(value) is type(c) and value == c for c in self.choices):
                return None
            return f"{said} one of {', '.join(str(c) for c in self.choices)}"
        bounds = self.bounds()
        if self.kind == "integer":
            if isinstance(value, int) and not isinstance(value, bool) and self._within(value):
                return None
            return f"{said} an integer {bounds}".rstrip()
        if not _is_number(value) or not math.isfinite(value):
            return f"{said} a finite number {bounds}".rstrip()
        if self._within(value):
            return None
        return f"{said} {'a finite number ' if self.whole else ''}{bounds}"

    def _within(self, v) -> bool:
        low_ok = self.low is None or (v > self.low if self.above else v >= self.low)
        return low_ok and (self.high is None or v <= self.high)

    def convert(self, value):
        """A valid value as its field holds it: a number as a float."""
        return float(value) if self.kind == "number" else value


def finite() -> Rule:
    return Rule("number")


def positive() -> Rule:
    return Rule("number", 0.0, above=True, whole=False)


def nonneg() -> Rule:
    return Rule("number", 0.0, whole=False)


def between(low: float, high: float | None = None) -> Rule:
    return Rule("number", low, high)


def integer(low: int, high: int | None = None) -> Rule:
    return Rule("integer", low, high)


def boolean() -> Rule:
    return Rule("boolean")


def one_of(choices) -> Rule:
    return Rule("choice", choices=tuple(choices))


def key(toml: str, default=MISSING, *, factory=MISSING, rule: Rule | None = None, **kw):
    """A field read from a file's key ``toml`` (``"section.key"`` in a scenario) under ``rule``: the file's
    allowed keys, its reader and the object's own checks all derive from this one declaration."""
    return field(default=default, default_factory=factory, metadata={"toml": toml, "rule": rule}, **kw)


def declared(cls) -> list:
    """``(field, toml key, rule)`` of each field of ``cls`` read from a file."""
    return [(f, f.metadata["toml"], f.metadata.get("rule")) for f in fields(cls) if f.metadata.get("toml")]


def file_keys(cls) -> set:
    """The keys of a file (or of one of its tables) that ``cls`` is read from."""
    return {toml for _, toml, _ in declared(cls)}


def rules(cls) -> dict:
    """File key -> its rule, of the fields of ``cls`` that have one."""
    return {toml: rule for _, toml, rule in declared(cls) if rule is not None}


def unknown_keys(table: dict, allowed, prefix: str = "") -> list[str]:
    """A problem for each key of ``table`` not in ``allowed`` (``prefix``: the table's name and a dot)."""
    names = ", ".join(sorted(allowed))
    return [f"{prefix}{k}: unknown key (allowed: {names})" for k in table if k not in allowed]


def read_settings(cls, table: dict, problems: list, *, section: str = "", label=None) -> dict:
    """The values of ``table`` (the file's ``section``, "" its top level) that obey their fields' rules, as
    ``field name -> value``; a problem for each that does not, naming its file key (or ``label(key)``: a
    command-line option)."""
    out = {}
    for f, toml, rule in declared(cls):
        if rule is None:
            continue
        sec, _, k = toml.rpartition(".")
        if sec != section or k not in table:
            continue
        p = rule.problem(label(k) if label else toml, table[k])
        if p is None:
            out[f.name] = rule.convert(table[k])
        else:
            problems.append(p)
    return out


def rule_problems(obj) -> list[str]:
    """Every field of ``obj`` that breaks its rule, named by its file key."""
    return [
        p
        for f, toml, rule in declared(type(obj))
        if rule is not None and (p := rule.problem(toml, getattr(obj, f.name))) is not None
    ]
