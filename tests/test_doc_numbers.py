"""Every number the docs quote from a run is checked against a run: a page that quotes a number the code no
longer gives fails here.

A quoted figure carries its source in a comment right after it (invisible in the rendered page):

    the shipped run gives 1.344 m/s²<!-- q: co("paper-sine").rms_acceleration --> ...

The expression is evaluated with ``co(scenario, **changes)`` (the co-simulation's metrics of a shipped
scenario, as shipped or changed: ``co("paper-sine", step=2.5e-4, parameters={"controller": {"variant":
"lqr"}})``), ``ref(scenario, **changes)`` (the monolithic reference's), ``red(a, b)`` (the reduction of ``a``
against ``b`` in %, positive when lower), ``run(...)``/``reference(...)`` (the whole ``Result``, for its
metadata or a signal), ``scenario(name, **changes)`` (the loaded ``Scenario``), ``recorded(name)`` (a
recorded benchmark, ``benchmarks/recorded/NAME.json``) and ``data(path)`` (a committed JSON file). The number just before the comment must equal the value rounded as
shown (its decimals, or its significant digits in exponent form). The tables the code generates are checked
by their own tests (tests/test_docs.py); these are the figures of the prose.
"""

from __future__ import annotations

import functools
import math
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
MARK = re.compile(r"<!-- q: (.+?) -->")
#: the last number before a marker: an optional sign (or the Unicode minus), digits, decimals, an exponent
NUMBER = re.compile(r"([−+-]?\d+(?:\.\d+)?(?:e[−+-]?\d+|·10\^[−-]?\d+)?)(?!.*\d)", re.S)


def quotes() -> list[tuple[str, str, str]]:
    """(where, shown text, expression) for every marker of every page."""
    out = []
    for page in PAGES:
        text = page.read_text()
        for m in MARK.finditer(text):
            before = text[max(0, m.start() - 60) : m.start()]
            found = NUMBER.search(before)
            line = text[: m.start()].count("\n") + 1
            out.append((f"{page.relative_to(ROOT)}:{line}", found.group(1) if found else "", m.group(1)))
    return out


@functools.cache
def _result(kind: str, scenario: str, changes: tuple):
    import pneucosim

    path = ROOT / "scenarios" / f"{scenario}.toml"
    fn = pneucosim.run if kind == "co" else pneucosim.reference
    return fn(path, **dict(_thaw(changes)))


def _key(changes: dict) -> tuple:
    def freeze(v):
        return tuple(sorted((k, freeze(x)) for k, x in v.items())) if isinstance(v, dict) else v

    return tuple(sorted((k, freeze(v)) for k, v in changes.items()))


def _thaw(changes: tuple) -> tuple:
    def thaw(v):
        return {k: thaw(x) for k, x in v} if isinstance(v, tuple) else v

    return tuple((k, thaw(v)) for k, v in changes)


def _json(path: Path):
    """A committed JSON file (a recorded benchmark, a recorded output), by key or as attributes."""
    import json

    return json.loads(path.read_text(), object_hook=Metrics)


@functools.cache
def _scenario(name: str, changes: tuple):
    """A shipped scenario as loaded (its parameters, step, stop time): ``scenario("paper-sine").step``."""
    import pneucosim

    return pneucosim.load(ROOT / "scenarios" / f"{name}.toml", **dict(_thaw(changes)))


class Metrics(dict):
    """A run's metrics, by key or as attributes: ``co("paper-sine").rms_acceleration``."""

    def __getattr__(self, name):
        try:
            return self[name]
        except KeyError:
            raise AttributeError(name) from None


NAMESPACE = {
    "co": lambda name, **ch: Metrics(_result("co", name, _key(ch)).metrics),
    "ref": lambda name, **ch: Metrics(_result("ref", name, _key(ch)).metrics),
    "run": lambda name, **ch: _result("co", name, _key(ch)),
    "reference": lambda name, **ch: _result("ref", name, _key(ch)),
    "red": lambda a, b: 100.0 * (1.0 - a / b),
    "recorded": lambda name: _json(ROOT / "benchmarks" / "recorded" / f"{name}.json"),
    "data": lambda path: _json(ROOT / path),
    "scenario": lambda name, **ch: _scenario(name, _key(ch)),
    "abs": abs,
    "max": max,
    "min": min,
    "math": math,
}


def matches(shown: str, value: float) -> bool:
    """``shown`` is ``value`` as written: rounded to the decimals shown (or the significant digits before an
    exponent)."""
    text = shown.replace("−", "-").replace("+", "")
    if "e" in text or "·10^" in text:
        mantissa, exponent = re.split(r"e|·10\^", text)
        digits = len(mantissa.replace("-", "").replace(".", "").lstrip("0"))
        return (
            f"{value:.{max(digits - 1, 0)}e}"
            == f"{float(mantissa):.{max(digits - 1, 0)}f}e{int(exponent):+03d}"
        )
    decimals = len(text.split(".")[1]) if "." in text else 0
    return round(value, decimals) == float(text) or f"{value:.{decimals}f}" == f"{float(text):.{decimals}f}"


def test_every_marker_follows_a_number_and_parses():
    bad = [(w, e) for w, shown, e in quotes() if not shown]
    assert not bad, f"a q: marker with no number just before it: {bad}"
    for where, _, expr in quotes():
        compile(expr, where, "eval")


def test_the_check_tells_a_stale_number():
    assert matches("1.344", 1.34373) and matches("−20.2", -20.21) and matches("84.9", 84.93)
    assert not matches("1.344", 1.3456) and not matches("20.2", -20.2) and not matches("85", 84.4)
    assert matches("1.5e-05", 1.5e-5) and not matches("1.6e-05", 1.5e-5)


@pytest.mark.integration
@pytest.mark.slow
@pytest.mark.parametrize("where,shown,expr", quotes(), ids=[q[0] for q in quotes()])
def test_every_quoted_number_is_what_the_code_gives(where, shown, expr):
    value = eval(expr, {"__builtins__": {}}, NAMESPACE)
    assert matches(shown, float(value)), f"{where}: the page says {shown}, the code gives {value!r} ({expr})"
