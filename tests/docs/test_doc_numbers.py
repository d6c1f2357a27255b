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
by their own tests (tests/docs/test_docs.py); these are the figures of the prose.
"""

from __future__ import annotations

import functools
import math
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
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


@functools.cache
def _regressed(name: str, steps: tuple, horizon, changes: tuple):
    """``pneucosim.regress`` of a shipped scenario (a ``Table``): ``regressed("paper-sine-passive", [2e-3,
    1e-3, 5e-4], 2.0, extrapolation="zoh").column("plant.z_s order")``."""
    import pneucosim

    path = ROOT / "scenarios" / f"{name}.toml"
    return pneucosim.regress(path, list(steps), horizon, **dict(_thaw(changes)))


def _generated(name: str) -> dict:
    """The rows of the generated table ``<!-- regress:NAME:begin -->`` as committed (tests/docs/test_docs.py holds
    it to what the code gives), keyed by the first cell (``"0.004"``) or, in a ``--methods`` table, by method
    and setting (``"fixed zoh, h = 0.001 s"``). A cell is a number, a tuple (``a / b / c``, ``steps
    (rejected)``), None for a dash, or its text."""

    def cell(text: str):
        parts = [p.strip() for p in re.split(r" / | \(|\)", text) if p.strip()]
        values = [None if p == "—" else float(p) if re.fullmatch(r"[-+.\deE]+", p) else p for p in parts]
        return values[0] if len(values) == 1 else tuple(values)

    tag = re.escape(name)
    block = re.compile(rf"<!-- regress:{tag}:begin -->\n(.*?)<!-- regress:{tag}:end", re.S)
    for page in PAGES:
        m = block.search(page.read_text())
        if m:
            rows = m.group(1).split("\n")[:-1]
            lines = [[c.strip() for c in ln.strip().strip("|").split("|")] for ln in rows]
            head = lines[0]
            key = (lambda c: f"{c[0]}, {c[1]}") if head[1] == "setting" else (lambda c: c[0])
            return {key(c): Metrics(zip(head, map(cell, c))) for c in lines[2:]}
    raise KeyError(f"no generated table {name!r}")


def _diff(a, b, name: str | None = None) -> float:
    """The largest difference of signal ``name`` between two ``Result``s on the same grid; without a name,
    the largest over every signal they share, each relative to its largest magnitude in ``b``."""
    import numpy as np

    if name is not None:
        return float(np.max(np.abs(a.signals[name] - b.signals[name])))
    scale = {k: np.max(np.abs(b.signals[k])) for k in a.signals if k in b.signals}
    return max(float(np.max(np.abs(a.signals[k] - b.signals[k])) / s) for k, s in scale.items() if s > 0)


def _spread(name: str) -> float:
    """How far one timed repeat of a recorded benchmark lies from the median of its row, at most [%]."""
    import statistics

    series = []

    def walk(x):
        if isinstance(x, dict):
            for v in x.values():
                walk(v)
        elif isinstance(x, list) and x and all(isinstance(v, (int, float)) for v in x):
            series.append(x)
        elif isinstance(x, list) and x and all(isinstance(v, dict) for v in x):
            series.extend([r[k] for r in x] for k in x[0] if k.endswith("_s"))

    walk(_json(ROOT / "benchmarks" / "recorded" / f"{name}.json"))
    return max(100.0 * abs(v / statistics.median(s) - 1.0) for s in series for v in s)


def _wk_routes(result) -> Metrics:
    """``result``'s body acceleration weighted by W_k the former way (the four sections multiplied out, then
    ``scipy.signal.bilinear`` and ``tf2sos``) and by scipy's zero-pole route, against the section-wise filter
    the metrics use: ``tf2sos`` and ``zpk``, their largest difference relative to its largest value; ``rms``,
    the relative change of the W_k RMS the former way."""
    import numpy as np
    from pneucosim.orchestrator.studies import metrics, wk_weighting
    from scipy import signal

    acc, t = result.signals["plant.zddot_s"], result.signals["time"]
    fs = 1.0 / (t[1] - t[0])
    new = wk_weighting.wk_filter(acc, fs)
    num = den = np.array([1.0])
    for b, a in wk_weighting.wk_sections():
        num, den = np.polymul(num, np.trim_zeros(np.array(b), "f")), np.polymul(den, a)
    old = signal.sosfilt(signal.tf2sos(*signal.bilinear(num, den, fs)), acc)
    zpk = signal.sosfilt(signal.zpk2sos(*signal.bilinear_zpk(*signal.tf2zpk(num, den), fs)), acc)
    scale = float(np.max(np.abs(new)))
    return Metrics(
        tf2sos=float(np.max(np.abs(old - new))) / scale,
        zpk=float(np.max(np.abs(zpk - new))) / scale,
        rms=metrics.rms(old) / metrics.rms(new) - 1.0,
    )


def _defaults():
    """The FMUs' default parameters, the dataclasses they are built from: ``defaults().controller.g3_nominal``."""
    from pneucosim.controller.params import ControllerGains
    from pneucosim.fmus.models.plant import PlantParams
    from pneucosim.fmus.models.valve import ValveParams

    return Metrics(plant=PlantParams(), valve=ValveParams(), controller=ControllerGains())


def _linear_modes():
    """Eigenvalues [1/s] of the plant linearised at the nominal equilibrium (controller/lqr.py's model)."""
    import numpy as np
    from pneucosim.controller import lqr
    from pneucosim.controller.params import ControllerGains

    return np.linalg.eigvals(lqr.linearised(ControllerGains())[0])


def _lqr_gains(**weights):
    """The LQR's gains (controller parameters ``lqr_k1..6``) for Bryson's-rule scales other than the shipped."""
    from pneucosim.controller import lqr

    return {f"lqr_k{i}": k for i, k in enumerate(lqr.design(weights={**lqr.WEIGHTS, **weights}), 1)}


def _chatter_hz(result, signal="valve.u_applied", after=2.0):
    """How often ``signal`` of a ``Result`` swings through zero and back after ``after`` [Hz]."""
    import numpy as np

    t = result.signals["time"]
    s = np.sign(result.signals[signal][t > after])
    return np.count_nonzero(np.diff(s)) / 2.0 / (t[-1] - after)


def _start():
    """The paper scenario's start, from the plant's and valve's defaults: the force the bellow lacks at t = 0 [N]
    (``deficit``), the body's acceleration then [m/s²] (``acceleration``), the valve's flow at the command
    ``u_L`` [kg/s] (``flow``) and the time it takes that flow to make up the deficit [s] (``fill_time``),
    filling adiabatically at the initial bellow height."""
    from pneucosim.fmus.models import plant, valve

    p, v = plant.PlantParams(), valve.ValveParams()
    x = plant.initial_state(p)
    out = dict(zip(plant.OUTPUTS, plant.outputs(0.0, x, [0.0, 0.0, 0.0], p)))
    deficit = -plant.sprung_mass(0.0, p) * out["zddot_s"]
    flow = valve.mass_flow(valve.applied_voltage(v.u_L, v), x[4], v)
    rate = p.kappa * p.R * p.T * flow / (p.A_as * out["L"])
    return Metrics(deficit=deficit, acceleration=out["zddot_s"], flow=flow, fill_time=deficit / p.A_as / rate)


def _vs_ref(name, **changes):
    """Co-simulation against the reference [%], RMS body acceleration, positive where the co-simulation is
    higher: ``parameters`` go to both, the master's changes (step, extrapolation) to the co-simulation only."""
    both = {k: v for k, v in changes.items() if k == "parameters"}
    co = _result("co", name, _key(changes)).metrics["rms_acceleration"]
    return 100.0 * (co / _result("ref", name, _key(both)).metrics["rms_acceleration"] - 1.0)


@functools.cache
def _evaluated(name: str) -> Metrics:
    """A shipped scenario judged as ``pneucosim tune`` judges a candidate (``tune_score.evaluate``, default settings):
    ``score``, ``penalties`` and each run's metrics, ``evaluated("paper-sine-tuned").runs["reference"].adaptation``
    (runs: ``cosim h=0.001``, ``cosim h=0.00025``, ``reference``)."""
    import json

    from pneucosim.orchestrator.studies import tasks, tune, tune_score

    path = ROOT / "scenarios" / f"{name}.toml"
    row = tune_score.evaluate(tasks.scenario_payload(path), {"case": 0, "values": {}}, tune.Tuning(path, ()))
    return json.loads(json.dumps(row), object_hook=Metrics)


@functools.cache
def _reference_steps(name: str) -> int:
    """DOP853 steps of a shipped scenario's reference as ``max_reference_steps`` counts them (blocks of 64)."""
    from pneucosim.orchestrator.studies import reference

    polls = [0]

    def poll() -> bool:
        polls[0] += 1
        return False

    reference.simulate(_scenario(name, ()), stop=poll)
    return 64 * polls[0]


def _shipped() -> list[str]:
    """The shipped scenarios' names (scenarios/*.toml with a ``system``: not sweep or tuning files)."""
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib

    files = sorted((ROOT / "scenarios").glob("*.toml"))
    return [f.stem for f in files if "system" in tomllib.loads(f.read_text())]


def _rms_before(result, t: float, signal: str = "plant.zddot_s") -> float:
    """The RMS of ``signal`` over the whole run of ``result`` with only its samples before ``t`` counted (the
    rest as zero): what the start alone contributes."""
    x = result.signals[signal][result.signals["time"] < t]
    return float((x @ x / result.signals["time"].size) ** 0.5)


def _adaptation(label: str) -> dict:
    """One row of docs/tuning.md's adaptation study (orchestrator/studies/adaptation.py), by horizon:
    ``adaptation("paper-sine-tuned")[30.0]["guard_on"]["live"]``."""
    from pneucosim.orchestrator.studies import adaptation

    name, gains = adaptation.SCENARIOS[label]
    return adaptation.measure(name, ROOT, gains=gains)


@functools.cache
def _start_cost() -> dict:
    """The paper scenario's start with the valve held (``adaptation.start``): ``start_cost()["at u_L"]["t0"]``."""
    from pneucosim.orchestrator.studies import adaptation

    return adaptation.start("paper-sine", ROOT)


def _sweep(name: str):
    """A shipped sweep file as loaded: ``len(sweep("sweep-mass-road").cases())``."""
    from pneucosim.orchestrator.studies import sweep

    return sweep.load(ROOT / "scenarios" / f"{name}.toml")


NAMESPACE = {
    "co": lambda name, **ch: Metrics(_result("co", name, _key(ch)).metrics),
    "ref": lambda name, **ch: Metrics(_result("ref", name, _key(ch)).metrics),
    "run": lambda name, **ch: _result("co", name, _key(ch)),
    "reference": lambda name, **ch: _result("ref", name, _key(ch)),
    "red": lambda a, b: 100.0 * (1.0 - a / b),
    "recorded": lambda name: _json(ROOT / "benchmarks" / "recorded" / f"{name}.json"),
    "data": lambda path: _json(ROOT / path),
    "scenario": lambda name, **ch: _scenario(name, _key(ch)),
    "evaluated": _evaluated,
    "reference_steps": lambda *names: max(_reference_steps(n) for n in names or _shipped()),
    "rms_before": _rms_before,
    "shipped": _shipped,
    "sweep": _sweep,
    "len": len,
    "defaults": _defaults,
    "linear_modes": _linear_modes,
    "lqr_gains": _lqr_gains,
    "chatter_hz": _chatter_hz,
    "start": _start,
    "start_cost": _start_cost,
    "adaptation": _adaptation,
    "vs_ref": _vs_ref,
    "abs": abs,
    "max": max,
    "min": min,
    "math": math,
    "regressed": lambda name, steps, horizon=None, **ch: _regressed(name, tuple(steps), horizon, _key(ch)),
    "generated": _generated,
    "diff": _diff,
    "spread": _spread,
    "wk_routes": _wk_routes,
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
