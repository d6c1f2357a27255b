"""Scenario files (TOML): which system, parameter overrides per component, experiment, master and output.

    name = "paper-sine"                      # optional, default: the file's stem
    description = "..."
    system = "paper-loop.ssd"                # SSP system description, relative to this file

    [experiment]   start_time = 0.0, stop_time = 10.0
    [master]       algorithm = "jacobi" | "gauss-seidel", step = 1e-3 [s], step_timeout = 0 [s wall, 0 = none],
                   initial_exchange = "iterate" | "single-pass", exchange = "simultaneous" | "connection-order",
                   time = "nanoseconds" | "products" (t_n = t0 + n*h, each step h: as fmpy and containers count),
                   extrapolation = "zoh" | "linear" | "quadratic", extrapolate = {...}, rates = {...},
                   adaptive = {rtol, atol, h_min, h_max, safety} (algorithm = "adaptive")
    [output]       interval = 1e-3 [s], variables = ["plant.z_s", ...]
    [regress]      steps = [...] [s], horizon = 2.0 [s], thresholds = { "plant.z_s" = 1e-3, ... } (max errors)
    [parameters.<component>]  <parameter> = <value>    (on top of the SSD's bindings)

Parsed once into a frozen ``Scenario``; every problem in the file is reported together, each naming the key,
its value and what is allowed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from .errors import ScenarioError

ALGORITHMS = ("jacobi", "gauss-seidel", "adaptive")
EXTRAPOLATIONS = ("zoh", "linear", "quadratic")
ADAPTIVE_KEYS = {"rtol": 1e-3, "atol": 1e-6, "h_min": 1e-5, "h_max": 4e-3, "safety": 0.9}
INITIAL_EXCHANGE = ("iterate", "single-pass")
EXCHANGES = ("simultaneous", "connection-order")
TIME_GRIDS = ("nanoseconds", "products")
DEFAULT_RECORD = (
    "road.z_r",
    "plant.z_s",
    "plant.zdot_s",
    "plant.z_u",
    "plant.zdot_u",
    "plant.P",
    "plant.zddot_s",
    "plant.x5",
    "plant.F_t",
    "plant.RSD",
    "plant.RTF",
    "plant.L",
    "controller.u",
    "controller.e1",
    "controller.ppf_lower",
    "controller.ppf_upper",
    "controller.xhat1",
    "controller.xhat2",
    "controller.xhat5",
    "controller.ghat",
    "controller.theta2_norm",
    "controller.theta3_norm",
    "controller.thetaG_norm",
    "controller.ppf_violations",
    "controller.guard_active",
    "valve.u_applied",
    "valve.mdot",
)


@dataclass(frozen=True)
class Scenario:
    """A validated scenario. Times in s."""

    path: Path
    name: str
    description: str
    system: Path
    start_time: float = 0.0
    stop_time: float = 10.0
    step: float = 1e-3
    algorithm: str = "jacobi"
    initial_exchange: str = "iterate"  #: "iterate" until feedthrough settles, or one "single-pass"
    exchange: str = "simultaneous"  #: Jacobi: all outputs read, then all inputs set; or "connection-order"
    time_grid: str = "nanoseconds"  #: t_n from integer nanoseconds, or "products" t0 + n*h (as fmpy counts)
    extrapolation: str = "zoh"  #: inputs from the last 1, 2 or 3 communication points: zoh, linear, quadratic
    extrapolate: dict = field(
        default_factory=dict
    )  #: "component.input" -> extrapolation, overriding the global
    rates: dict = field(default_factory=dict)  #: component -> steps every ``rate`` base steps (multi-rate)
    adaptive: dict = field(default_factory=lambda: dict(ADAPTIVE_KEYS))  #: error control of "adaptive"
    step_timeout: float = 0.0
    output_interval: float = 1e-3
    record: tuple = DEFAULT_RECORD
    parameters: dict = field(default_factory=dict)  #: component -> {parameter: value}
    regress_steps: tuple = (4e-3, 2e-3, 1e-3, 5e-4)
    regress_horizon: float | None = None  #: stop time for `regress` (None: the scenario's stop_time)
    thresholds: dict = field(default_factory=dict)  #: "component.variable" -> max abs error

    @property
    def n_steps(self) -> int:
        return round((self.stop_time - self.start_time) / self.step)

    def with_changes(self, **changes) -> Scenario:
        from dataclasses import replace

        return replace(self, **changes)


_KEYS = {
    "": {"name", "description", "system", "experiment", "master", "output", "parameters", "regress"},
    "experiment": {"start_time", "stop_time"},
    "master": {
        "algorithm",
        "step",
        "step_timeout",
        "initial_exchange",
        "exchange",
        "time",
        "extrapolation",
        "extrapolate",
        "rates",
        "adaptive",
    },
    "output": {"interval", "variables"},
    "regress": {"steps", "horizon", "thresholds"},
}


def _number(problems, where, value, *, positive=False, nonneg=False):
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


def is_sweep_file(path) -> bool:
    """True if ``path`` reads as a sweep file (it names a ``base`` scenario) rather than a scenario."""
    try:
        data = tomllib.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return False
    return "base" in data and "system" not in data


def load(path) -> Scenario:
    """Read and validate a scenario file; raise ``ScenarioError`` listing every problem."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ScenarioError(path, [f"cannot read the scenario file: {exc.strerror or exc}"]) from exc
    except UnicodeDecodeError as exc:
        raise ScenarioError(path, [f"not a text file: {exc}"]) from exc
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(path, [f"not valid TOML: {exc}"]) from exc
    return from_dict(data, path)


def from_dict(data: dict, path: Path) -> Scenario:
    """Validate a parsed scenario table (``path`` resolves the system file and names the file in errors)."""
    path = Path(path)
    problems: list[str] = []
    for section, allowed in _KEYS.items():
        table = data if section == "" else data.get(section, {})
        if not isinstance(table, dict):
            problems.append(f"[{section}] = {table!r}: must be a table")
            continue
        for key in table:
            if key not in allowed:
                where = key if section == "" else f"{section}.{key}"
                problems.append(f"{where}: unknown key (allowed: {', '.join(sorted(allowed))})")

    def table(name):
        t = data.get(name, {})
        return t if isinstance(t, dict) else {}

    kw: dict = {}
    name = data.get("name", path.stem)
    if not isinstance(name, str) or not name or any(c in name for c in "/\\\0"):
        problems.append(f"name = {name!r}: must be a non-empty string without path separators")
        name = path.stem
    description = data.get("description", "")
    if not isinstance(description, str):
        problems.append(f"description = {description!r}: must be a string")
        description = ""
    system = data.get("system")
    if not isinstance(system, str) or not system:
        problems.append(f"system = {system!r}: must name an SSD file (relative to {path.parent})")
        system_path = path
    else:
        system_path = (path.parent / system).resolve()
        if not system_path.is_file():
            problems.append(f"system = {system!r}: no such file {system_path}")

    exp, master, out, reg = table("experiment"), table("master"), table("output"), table("regress")
    for key, target, t, opts in (
        ("start_time", "start_time", exp, {}),
        ("stop_time", "stop_time", exp, {"positive": True}),
        ("step", "step", master, {"positive": True}),
        ("step_timeout", "step_timeout", master, {"nonneg": True}),
        ("interval", "output_interval", out, {"positive": True}),
    ):
        if key in t:
            section = {id(exp): "experiment", id(master): "master", id(out): "output"}[id(t)]
            v = _number(problems, f"{section}.{key}", t[key], **opts)
            if v is not None:
                kw[target] = v
    start, stop = kw.get("start_time", 0.0), kw.get("stop_time", 10.0)
    step = kw.get("step", 1e-3)
    if stop <= start:
        problems.append(f"experiment.stop_time = {stop!r}: must exceed start_time = {start!r}")
    elif "step" in kw or "stop_time" in kw or "start_time" in kw:
        if not _is_multiple(stop - start, step):
            problems.append(
                f"master.step = {step!r}: must divide stop_time - start_time = {stop - start!r} into "
                f"whole steps"
            )
    if "output_interval" in kw and not _is_multiple(kw["output_interval"], step):
        problems.append(
            f"output.interval = {kw['output_interval']!r}: must be a whole multiple of master.step = {step!r}"
        )
    for key, allowed in (
        ("algorithm", ALGORITHMS),
        ("initial_exchange", INITIAL_EXCHANGE),
        ("exchange", EXCHANGES),
        ("time", TIME_GRIDS),
        ("extrapolation", EXTRAPOLATIONS),
    ):
        if key in master:
            v = master[key]
            if not isinstance(v, str) or v not in allowed:
                problems.append(f"master.{key} = {v!r}: must be one of {', '.join(allowed)}")
            else:
                kw["time_grid" if key == "time" else key] = v
    ext = master.get("extrapolate", {})
    if not isinstance(ext, dict):
        problems.append(f'master.extrapolate = {ext!r}: must be a table of "component.input" = extrapolation')
    else:
        for k, v in ext.items():
            if k.count(".") != 1 or not isinstance(v, str) or v not in EXTRAPOLATIONS:
                problems.append(
                    f'master.extrapolate.{k} = {v!r}: key "component.input", value one of '
                    f"{', '.join(EXTRAPOLATIONS)}"
                )
        kw["extrapolate"] = dict(ext)
    rates = master.get("rates", {})
    if not isinstance(rates, dict):
        problems.append(
            f"master.rates = {rates!r}: must be a table of component = integer multiple of master.step"
        )
    else:
        for k, v in rates.items():
            if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= 10**6:
                problems.append(f"master.rates.{k} = {v!r}: must be an integer >= 1 (steps of master.step)")
            elif (round((stop - start) / step) % v) != 0:
                problems.append(
                    f"master.rates.{k} = {v!r}: must divide the number of steps "
                    f"{round((stop - start) / step)}"
                )
        kw["rates"] = dict(rates)
    ad = master.get("adaptive", {})
    if not isinstance(ad, dict):
        problems.append(f"master.adaptive = {ad!r}: must be a table ({', '.join(ADAPTIVE_KEYS)})")
    else:
        merged = dict(ADAPTIVE_KEYS)
        for k, v in ad.items():
            if k not in ADAPTIVE_KEYS:
                problems.append(f"master.adaptive.{k}: unknown key (allowed: {', '.join(ADAPTIVE_KEYS)})")
            else:
                val = _number(problems, f"master.adaptive.{k}", v, positive=True)
                if val is not None:
                    merged[k] = val
        if merged["h_min"] > merged["h_max"]:
            problems.append(
                f"master.adaptive.h_min = {merged['h_min']!r}: must not exceed h_max = {merged['h_max']!r}"
            )
        if not merged["safety"] < 1.0:
            problems.append(f"master.adaptive.safety = {merged['safety']!r}: must be < 1")
        kw["adaptive"] = merged
    alg = kw.get("algorithm", "jacobi")
    if alg == "gauss-seidel" and (
        kw.get("rates") or kw.get("extrapolation", "zoh") != "zoh" or kw.get("extrapolate")
    ):
        problems.append(
            'master.algorithm = \'gauss-seidel\': multi-rate and extrapolation need "jacobi" or "adaptive"'
        )
    if kw.get("exchange") == "connection-order" and (
        alg != "jacobi" or kw.get("rates") or kw.get("extrapolate") or kw.get("extrapolation", "zoh") != "zoh"
    ):
        problems.append(
            "master.exchange = 'connection-order': only for single-rate \"jacobi\" with zero-order hold"
        )
    if kw.get("time_grid") == "products" and (alg == "adaptive" or kw.get("rates")):
        problems.append(
            'master.time = \'products\': only for a fixed single-rate step ("jacobi", "gauss-seidel")'
        )
    if alg == "adaptive" and kw.get("rates"):
        problems.append("master.algorithm = 'adaptive': multi-rate is not combined with the adaptive step")
    if "variables" in out:
        variables = out["variables"]
        if (
            not isinstance(variables, list)
            or not variables
            or not all(isinstance(v, str) and v.count(".") == 1 for v in variables)
        ):
            problems.append(
                f'output.variables = {variables!r}: must be a non-empty list of "component.variable"'
            )
        else:
            kw["record"] = tuple(dict.fromkeys(variables))
    if "steps" in reg:
        steps = reg["steps"]
        if not isinstance(steps, list) or len(steps) < 2:
            problems.append(f"regress.steps = {steps!r}: must be a list of at least two step sizes [s]")
        else:
            vals = [_number(problems, "regress.steps[]", s, positive=True) for s in steps]
            if all(v is not None for v in vals):
                kw["regress_steps"] = tuple(vals)
    if "horizon" in reg:
        v = _number(problems, "regress.horizon", reg["horizon"], positive=True)
        if v is not None:
            kw["regress_horizon"] = v
    if "thresholds" in reg:
        th = reg["thresholds"]
        if not isinstance(th, dict):
            problems.append(
                f'regress.thresholds = {th!r}: must be a table of "component.variable" = max error'
            )
        else:
            kw["thresholds"] = {
                k: v
                for k, v in th.items()
                if _number(problems, f"regress.thresholds.{k}", v, positive=True) is not None
            }
    params = data.get("parameters", {})
    if not isinstance(params, dict):
        problems.append(f"parameters = {params!r}: must be a table of component tables")
        params = {}
    clean = {}
    for comp, values in params.items():
        if not isinstance(values, dict):
            problems.append(f"parameters.{comp} = {values!r}: must be a table of parameter = value")
            continue
        for k, v in values.items():
            if isinstance(v, (dict, list)) or v is None:
                problems.append(f"parameters.{comp}.{k} = {v!r}: must be a number, string or boolean")
            elif isinstance(v, float) and not math.isfinite(v):
                problems.append(f"parameters.{comp}.{k} = {v!r}: must be finite")
        clean[comp] = dict(values)
    kw["parameters"] = clean
    if problems:
        raise ScenarioError(path, problems)
    return Scenario(path=path, name=name, description=description, system=system_path, **kw)
