"""The sweep file: its keys, axes and cases (``sweep.py`` runs them). See ``sweep.py`` for the format."""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from ..engine import toml_file
from ..engine.errors import ScenarioError
from ..engine.stop_signals import checkpoint
from ..engine.toml_file import Rule, integer, key, one_of, read_settings, unknown_keys
from . import metrics as _m

MODES = ("grid", "monte-carlo", "both")
#: the most cases a sweep file may make (grid points x samples): listing them takes a few seconds and about
#: 100 MB; at seconds a case this is days of work. Larger studies are several sweep files.
MAX_CASES = 100_000
DISTRIBUTIONS = {"uniform": ("low", "high"), "normal": ("mean", "std"), "choice": ("values",)}


#: what a sweep records of each case unless its file says
_METRICS = ("rms_acceleration", "max_abs_rsd", "max_rtf", "rms_command")


def _keys(*toml: str):
    """The sweep file's keys a field is read from: the allowed keys are derived from the fields."""
    return {"toml": toml}


@dataclass(frozen=True)
class Axis:
    name: str = field(metadata=_keys("name"))
    #: ``parameter = "component.parameter"`` gives both
    component: str = field(metadata=_keys("parameter"))
    parameter: str = field(metadata=_keys("parameter"))
    #: grid values, listed or as ``range = [start, stop, count]``
    values: tuple | None = field(default=None, metadata=_keys("values", "range"))
    #: Monte Carlo distribution
    distribution: dict | None = field(default=None, metadata=_keys("distribution"))


@dataclass(frozen=True)
class Sweep:
    path: Path
    base: Path = key("base")
    mode: str = key("mode", "grid", rule=one_of(MODES))
    samples: int = key("samples", 10, rule=integer(1, MAX_CASES))
    seed: int = key("seed", 0, rule=integer(0))
    #: [s] each case's stop time (default: the base scenario's)
    stop_time: float | None = key("stop_time", None, rule=Rule("number", 0.0, above=True, unit=" [s]"))
    metrics: tuple = key("metrics", _METRICS)
    axes: tuple = key("axis", factory=tuple)

    def cases(self) -> list[dict]:
        """Every case: ``{"case": id, "values": {axis: value}}``; the id hashes the values (stable for resume)."""
        grid = [a for a in self.axes if a.values is not None]
        mc = [a for a in self.axes if a.distribution is not None]
        points = [
            dict(zip([a.name for a in grid], combo)) for combo in itertools.product(*[a.values for a in grid])
        ]
        if self.mode == "grid" or not mc:
            draws = [{}]
        else:
            rng = np.random.Generator(np.random.PCG64(self.seed))
            draws = []
            for i in range(self.samples):
                if i % 1000 == 0:
                    checkpoint()  # a safe point: a signal stops a long listing (``check`` of many samples)
                d = {}
                for a in mc:
                    dist = a.distribution
                    if dist["kind"] == "uniform":
                        d[a.name] = float(rng.uniform(dist["low"], dist["high"]))
                    elif dist["kind"] == "normal":
                        d[a.name] = float(rng.normal(dist["mean"], dist["std"]))
                    else:
                        d[a.name] = dist["values"][int(rng.integers(len(dist["values"])))]
                draws.append(d)
        if self.mode == "monte-carlo":
            points = [{}]
        cases = []
        for p in points:
            for d in draws:
                if len(cases) % 1000 == 0:
                    checkpoint()
                values = {**p, **d}
                key = json.dumps(values, sort_keys=True)
                cases.append({"case": hashlib.sha256(key.encode()).hexdigest()[:12], "values": values})
        return cases


def _file_keys(cls) -> set:
    """The keys of ``cls``'s table: an axis's fields name one or more (``values`` or ``range``)."""
    return {k for f in fields(cls) for k in _names(f.metadata.get("toml", ()))}


def _names(toml) -> tuple:
    return (toml,) if isinstance(toml, str) else tuple(toml)


_TOP, _AXIS = _file_keys(Sweep), _file_keys(Axis)


def _top_level(data: dict, path: Path, problems: list) -> dict:
    """The file's keys other than the axes, checked: ``base`` (resolved), ``mode``, ``samples``, ``seed``,
    ``stop_time``, ``metrics``."""
    problems += unknown_keys(data, _TOP)
    base, base_path = data.get("base"), path
    if not isinstance(base, str) or not base:
        problems.append(f"base = {base!r}: must name the base scenario file (relative to {path.parent})")
    else:
        base_path = (path.parent / base).resolve()
        if not base_path.is_file():
            problems.append(f"base = {base!r}: no such file {base_path}")
    # the settings' rules are declared with the fields; a refused value stays as it is, for the checks of
    # the whole to tell apart from a default
    settings = {
        "mode": Sweep.mode,
        "samples": Sweep.samples,
        "seed": Sweep.seed,
        "stop_time": Sweep.stop_time,
    }
    settings.update({k: data[k] for k in settings if k in data})
    settings.update(read_settings(Sweep, data, problems))
    return {"base": base_path, **settings, "metrics": _metrics(data, problems)}


def _metrics(data: dict, problems: list) -> list:
    mets = data.get("metrics", list(_METRICS))
    if not isinstance(mets, list) or not mets or not all(isinstance(m, str) for m in mets):
        problems.append(f"metrics = {mets!r}: must be a non-empty list of metric names")
        return []
    for m in mets:
        if m not in _m.NAMES:
            problems.append(f"metrics: {m!r} is not a metric (metrics: {', '.join(_m.NAMES)})")
    return mets


def _finite_numbers(d: dict, keys) -> bool:
    return all(
        isinstance(d[k], (int, float)) and not isinstance(d[k], bool) and math.isfinite(d[k]) for k in keys
    )


def _grid_values(where: str, kind: str, a: dict, problems: list):
    """The grid values of an axis with ``values`` or ``range``, or None (a problem said why)."""
    if kind == "values":
        v = a["values"]
        if not isinstance(v, list) or not v or any(isinstance(x, (list, dict)) for x in v):
            problems.append(f"{where}.values = {v!r}: must be a non-empty list of numbers or strings")
            return None
        if any(isinstance(x, float) and not math.isfinite(x) for x in v):
            problems.append(f"{where}.values = {v!r}: must be finite")
            return None
        return tuple(v)
    r = a["range"]
    ok = (
        isinstance(r, dict)
        and set(r) == {"start", "stop", "num"}
        and _finite_numbers(r, r)
        and isinstance(r["num"], int)
        and 1 <= r["num"] <= MAX_CASES
    )
    if not ok:
        problems.append(
            f"{where}.range = {r!r}: must be {{start = number, stop = number, num = integer in [1, {MAX_CASES}]}}"
        )
        return None
    return tuple(float(x) for x in np.linspace(r["start"], r["stop"], r["num"]))


def _distribution(where: str, d, problems: list):
    """A Monte Carlo axis's distribution, checked, or None (a problem said why)."""
    dkind = d.get("kind") if isinstance(d, dict) else None
    if not isinstance(dkind, str) or dkind not in DISTRIBUTIONS:
        problems.append(f"{where}.distribution = {d!r}: kind must be one of {', '.join(DISTRIBUTIONS)}")
        return None
    need = DISTRIBUTIONS[dkind]
    if set(d) != {"kind", *need}:
        problems.append(f"{where}.distribution: {dkind} takes exactly {', '.join(need)}")
    elif dkind == "choice":
        if isinstance(d["values"], list) and d["values"]:
            return dict(d)
        problems.append(f"{where}.distribution.values = {d['values']!r}: must be a non-empty list")
    elif not _finite_numbers(d, need):
        problems.append(f"{where}.distribution: {', '.join(need)} must be finite numbers")
    elif dkind == "uniform" and not d["low"] < d["high"]:
        problems.append(f"{where}.distribution: low = {d['low']!r} must be < high = {d['high']!r}")
    elif dkind == "normal" and not d["std"] > 0:
        problems.append(f"{where}.distribution.std = {d['std']!r}: must be > 0")
    else:
        return dict(d)
    return None


def _axis(i: int, a, names: set, problems: list):
    """The ``[[axis]]`` table number ``i``, checked, or None (a problem said why)."""
    where = f"axis[{i}]"
    if not isinstance(a, dict):
        problems.append(f"{where} = {a!r}: must be a table")
        return None
    problems += unknown_keys(a, _AXIS, f"{where}.")
    name, param = a.get("name"), a.get("parameter")
    if not isinstance(name, str) or not name or name in names:
        problems.append(f"{where}.name = {name!r}: must be a unique non-empty string")
    else:
        names.add(name)
    if not isinstance(param, str) or param.count(".") != 1:
        problems.append(f'{where}.parameter = {param!r}: must be "component.parameter"')
        return None
    comp, par = param.split(".")
    kinds = [k for k in ("values", "range", "distribution") if k in a]
    if len(kinds) != 1:
        problems.append(f"{where}: needs exactly one of values, range, distribution (has {kinds or 'none'})")
        return None
    if kinds[0] == "distribution":
        d = _distribution(where, a["distribution"], problems)
        return None if d is None else Axis(name, comp, par, distribution=d)
    values = _grid_values(where, kinds[0], a, problems)
    return None if values is None else Axis(name, comp, par, values=values)


def is_sweep_file(path) -> bool:
    """True if ``path`` reads as a sweep file (it names a ``base`` scenario) rather than a scenario."""
    data = toml_file.peek(path)
    return data is not None and "base" in data and "system" not in data


def load(path) -> Sweep:
    """Read and validate a sweep file; raise ``ScenarioError`` listing every problem."""
    path = Path(path)
    data = toml_file.read(path, "sweep file")
    problems = []
    top = _top_level(data, path, problems)
    raw = data.get("axis", [])
    if not isinstance(raw, list) or not raw:
        problems.append("axis: at least one [[axis]] table is needed")
        raw = []
    names = set()
    axes = [ax for ax in (_axis(i, a, names, problems) for i, a in enumerate(raw)) if ax is not None]
    mode = top["mode"]
    if mode != "grid" and not any(a.distribution for a in axes) and not problems:
        problems.append(f"mode = {mode!r}: needs at least one axis with a distribution")
    if mode == "grid" and any(a.distribution for a in axes):
        problems.append('mode = \'grid\': an axis has a distribution; use mode = "monte-carlo" or "both"')
    samples = top["samples"]
    n = 1 if mode == "monte-carlo" else math.prod(len(a.values) for a in axes if a.values is not None)
    if mode != "grid" and any(a.distribution for a in axes):  # the samples' own bound is checked above
        n *= (
            samples
            if isinstance(samples, int) and not isinstance(samples, bool) and 1 <= samples <= MAX_CASES
            else 1
        )
    if n > MAX_CASES:
        problems.append(f"the sweep makes {n} cases (grid points x samples): at most {MAX_CASES} are allowed")
    if problems:
        raise ScenarioError(path, problems)
    stop = top["stop_time"]
    return Sweep(
        path,
        top["base"],
        mode,
        top["samples"],
        top["seed"],
        float(stop) if stop is not None else None,
        tuple(top["metrics"]),
        tuple(axes),
    )
