"""``pneucosim tune``: controller FMU parameters optimised for a robust objective, evaluations on Dask.

A tuning spec names a base scenario, the parameters to tune and the budget; on the command line
(``pneucosim tune SCENARIO --params k1,k2,omegaG``) or as a TOML file::

    base = "paper-sine.toml"                 # relative to this file
    budget = 400                             # evaluations, about
    seed = 1
    [[param]]
    name = "omegaG"                          # a parameter of the controller FMU
    low = 1e-3                               # bounds (default: pneucosim's per-parameter defaults)
    high = 10.0
    log = true                               # searched on a log scale (default for gains spanning decades)

The robust objective every candidate is judged by is ``tune_score.py``'s; the search, ``tune_search.py``'s.

**The optimiser** is ``scipy.optimize.differential_evolution`` (already a dependency: a population method
that needs no gradients, copes with the rough landscape a saturating valve makes, and evaluates a whole
population at once, which is what Dask workers want). It is seeded, so the same spec proposes the same
candidates in the same order: every finished evaluation is appended to ``evaluations.jsonl``, and a
re-run into the same ``--out`` replays the search, reading what is done instead of running it (resume).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from ..engine import toml_file
from ..engine.errors import ScenarioError
from ..engine.toml_file import (
    between,
    boolean,
    file_keys,
    finite,
    integer,
    key,
    positive,
    read_settings,
    rules,
    unknown_keys,
)
from . import cosim, tune_cases
from .tune_design import DESIGN_BOUNDS, RATIO_BOUNDS, RATIOS, is_design_weight

#: name -> (low, high, log scale): where each gain of the controller is searched unless the spec says
BOUNDS = {
    **{k: (1.0, 300.0, True) for k in ("k1", "k2", "k3")},
    "a1": (1.0, 300.0, True),
    "a2": (1.0, 3000.0, True),
    "a3": (1.0, 3000.0, True),
    **{k: (1e-3, 100.0, True) for k in ("omega2", "omega3", "omegaG", "varpi1", "varpi2", "varpi3")},
    **{k: (1e-3, 10.0, True) for k in ("varsigma2", "varsigma3", "varsigmaG")},
    "rho_m": (30.0, 3000.0, True),
    "o_m": (0.1, 1.0, False),
    # the PPF: lambda_0 above |e_1(0)|/tau (5 cm / 0.98); a candidate with lambda_inf >= lambda_0 is refused
    "lambda_0": (0.052, 10.0, True),
    "lambda_inf": (1e-3, 0.5, True),
    "gamma": (0.01, 20.0, True),
    "guard_fraction": (0.01, 0.9, False),
    **{k: (1e-3, 100.0, True) for k in ("s_x1", "s_x2", "s_x5")},
    **{f"lqr_{k}": b for k, b in DESIGN_BOUNDS.items()},
    **RATIO_BOUNDS,  # lambda_inf_ratio, a3_ratio: the controller's conditions held by construction
}


@dataclass(frozen=True)
class Param:
    name: str = key("name")
    low: float = key("low", rule=finite())
    high: float = key("high", rule=finite())
    log: bool = key("log", rule=boolean())
    #: where the search starts (default: the base scenario's value); outside the hash of a tuning that
    #: names none, so that the logs of earlier tunings still resume (``tune_search.context``)
    start: float | None = key("start", None, rule=finite(), repr=False)

    def value(self, u: float) -> float:
        """The parameter at ``u`` in [0, 1] of its range."""
        if self.log:
            return math.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low)))
        return self.low + u * (self.high - self.low)


@dataclass(frozen=True)
class Tuning:
    base: Path = key("base")
    params: tuple = key("param")
    budget: int = key("budget", 200, rule=integer(4, 1_000_000))
    #: the optimiser's generator takes 32 bits: no silent folding
    seed: int = key("seed", 1, rule=integer(0, 2**32 - 1))
    component: str = "controller"
    #: the second co-simulation's step is the scenario's divided by this
    finer: int = key("finer", 4, rule=integer(2, 1000))
    reference: bool = key("reference", True, rule=boolean())
    max_rtf: float = 1.0
    max_abs_rsd: float = 1.0
    settle: float = 0.5  #: [s] RSD counts from here
    max_guard_fraction: float = key("max_guard_fraction", 0.05, rule=between(0.0, 1.0))
    #: largest relative spread of the runs' RMS acceleration before a penalty
    max_spread: float = key("max_spread", 0.03, rule=between(0.0))
    #: the theta_G adaptation must move |theta_G| by at least this fraction of its start in every run: a
    #: tuning may not win by freezing the adaptation (0 turns the constraint off)
    min_adaptation: float = key("min_adaptation", 0.05, rule=between(0.0))
    #: a candidate whose reference needs more DOP853 steps fails (a chattering loop can take 10^8): a limit
    #: of work, not of time, so that a tuning proposes the same candidates on every machine; the shipped
    #: scenarios need at most about 30 000
    max_reference_steps: int = key("max_reference_steps", 250_000, rule=integer(1000, 10**9))
    #: [m/s^2] a bar on the base scenario's worst RMS body acceleration: ``10 x`` its relative excess is a
    #: penalty (a road set's mean can otherwise give the base away, docs/tuning.md); None: no bar
    max_base_rms: float | None = key("max_base_rms", None, rule=positive())
    #: the road set (``tune_cases.py``): the cases every candidate is judged on besides the base, and the
    #: held-out cases the best is judged on at the end
    cases: tuple = key("case", ())
    held_out: tuple = key("held_out", ())
    path: Path | None = field(default=None, compare=False)

    def population(self) -> int:
        """Candidates per generation (differential evolution: a multiple of the number of parameters)."""
        return max(4, min(8 * len(self.params), self.budget // 2))


#: the tuning file's keys, top level and in each ``[[param]]`` (from the dataclasses; ``road_set`` names a
#: file of cases, read into ``cases`` and ``held_out``)
TOP_KEYS, PARAM_KEYS = file_keys(Tuning) | {"road_set"}, file_keys(Param)
#: the rules of the settings, file key -> ``Rule`` (declared with the fields); the command line's --budget,
#: --seed and --min-adaptation obey the same
RULES = rules(Tuning)


def _param(where: str, spec: dict, names: set, problems: list) -> Param | None:
    """One parameter to tune (``spec``: its file table, or ``{"name": ...}`` from --params), or None (a
    problem said why). Every problem of the table is listed, not only its first."""
    problems += unknown_keys(spec, PARAM_KEYS, f"{where}.")
    before = len(problems)
    given = read_settings(Param, spec, problems, label=lambda k: f"{where}.{k}")  # low, high, log
    name = spec.get("name")
    if not isinstance(name, str) or not name.strip():
        problems.append(f"{where}.name = {name!r}: must be a parameter name (a non-empty string)")
        return None
    if name in names:
        problems.append(f"{where}.name = {name!r}: {name!r} is tuned twice (each parameter once)")
        return None
    names.add(name)
    default = BOUNDS.get(name)
    if default is None and not {"low", "high"} <= set(spec):
        problems.append(
            f"{where}: {name!r}: no default bounds; give low and high (tunable by default: "
            f"{', '.join(sorted(BOUNDS))}{'; a tuning file gives others their bounds' if where[0] == '-' else ''})"
        )
        return None
    if len(problems) > before:  # a value of the table is refused: its bounds are not known
        return None
    low, high, log = (given.get(k, d) for k, d in zip(("low", "high", "log"), default or (None, None, False)))
    if not low < high or (log and low <= 0):
        problems.append(
            f"{where}: {name}: bounds [{low!r}, {high!r}]{' (log)' if log else ''} are empty (need low < high, "
            "and low > 0 on a log scale)"
        )
        return None
    start = given.get("start")
    if start is not None and not low <= start <= high:
        problems.append(f"{where}.start = {start!r}: must lie within the bounds [{low!r}, {high!r}]")
        return None
    return Param(name, low, high, log, start)


def from_command_line(
    scenario: str, params: str, budget: int, seed: int, min_adaptation: float | None = None
) -> Tuning:
    """The tuning of ``pneucosim tune SCENARIO --params ...``: every argument checked, every problem listed."""
    problems = []
    names = [n.strip() for n in params.split(",") if n.strip()]
    if not names or len(set(names)) != len(names):
        problems.append(f"--params {params!r}: a comma-separated list of distinct parameter names")
        names = list(dict.fromkeys(names))
    seen: set = set()
    prms = [_param(f"--params {n}", {"name": n}, seen, problems) for n in names]
    options = {"budget": budget, "seed": seed, "min_adaptation": min_adaptation}
    valid = read_settings(Tuning, _given(options), problems, label=_option)
    # the base scenario's checks too, with what is valid of the rest: every problem at once
    t = Tuning(Path(scenario), tuple(p for p in prms if p is not None), **valid)
    try:
        problems += _against_base(t, lambda i, name: f"--params {name}", base_problems=False)
    except ScenarioError as exc:  # the scenario's own problems, and the options' beside them
        raise ScenarioError(exc.path, exc.problems + problems) from None
    if problems:
        raise ScenarioError("pneucosim tune", problems)
    return t


def _option(key: str) -> str:
    return f"--{key.replace('_', '-')}"


def _given(options: dict | None) -> dict:
    """The options given on the command line (None: not given)."""
    return {k: v for k, v in (options or {}).items() if v is not None}


def is_tuning_file(path) -> bool:
    """True if ``path`` reads as a tuning file: it has ``[[param]]`` tables and is neither a scenario (no
    ``system``) nor a sweep (no ``[[axis]]``)."""
    data = toml_file.peek(path)
    return data is not None and "param" in data and "system" not in data and "axis" not in data


def load(path, overrides: dict | None = None) -> Tuning:
    """A tuning file (TOML), validated like a scenario or sweep file: every problem listed in one
    ``ScenarioError``. ``overrides``: settings given on the command line (``budget``, ``seed``,
    ``min_adaptation``), checked by the same rules and named as their options."""
    path = Path(path)
    data = toml_file.read(path, "tuning file")
    problems = unknown_keys(data, TOP_KEYS)
    base, base_path = data.get("base"), None
    if not isinstance(base, str) or not base:
        problems.append(f"base = {base!r}: must name the base scenario file (relative to {path.parent})")
    else:
        base_path = (path.parent / base).resolve()
        if not base_path.is_file():
            problems.append(f"base = {base!r}: no such file {base_path}")
            base_path = None
    raw = data.get("param")
    if not isinstance(raw, list) or not raw or not all(isinstance(p, dict) for p in raw):
        problems.append(
            f"param{'' if raw is None else f' = {raw!r}'}: needs at least one [[param]] table with a name (and low, high, log)"
        )
        raw = [p for p in raw if isinstance(p, dict)] if isinstance(raw, list) else []
    names: set = set()
    prms = [_param(f"param[{i}]", p, names, problems) for i, p in enumerate(raw)]
    settings = read_settings(Tuning, data, problems)  # each by its field's rule
    settings.update(read_settings(Tuning, _given(overrides), problems, label=_option))
    settings["cases"], settings["held_out"] = tune_cases.read(data, path.parent, base_path, problems)
    if base_path is not None:  # checked against the base with what is valid of the rest
        good = [(i, p) for i, p in enumerate(prms) if p is not None]
        t = Tuning(base_path, tuple(p for _, p in good), path=path, **settings)
        problems += _against_base(t, lambda i, name: f"param[{good[i][0]}]")
    if problems:
        raise ScenarioError(path, problems)
    return t


def _against_base(t: Tuning, where, *, base_problems: bool = True) -> list[str]:
    """The tuning's problems that need its base scenario: the base itself, the parameters (Real parameters of
    the component) and the finer step (a valid step of the base)."""
    try:
        sc = cosim.load(t.base)
        _, mds, _ = cosim.load_system(sc)
    except ScenarioError as exc:
        if not base_problems:  # the scenario given on the command line: its own error, as `run` gives it
            raise
        return [f"base {t.base.name}: {p}" for p in exc.problems]
    variables = {v.name: v for v in mds[t.component].modelVariables if v.causality == "parameter"}
    variant = bound_values(t, sc, mds).get("variant")
    problems, names = [], {p.name for p in t.params}
    for i, p in enumerate(t.params):
        v = variables.get(p.name)
        if is_design_weight(p.name):
            if variant != "lqr":
                problems.append(f"{where(i, p.name)}: {p.name!r} is a weight of the LQR's design: the base "
                                f"scenario's controller must be variant = \"lqr\" (it is {variant!r})")  # fmt: skip
        elif p.name in RATIOS:
            if RATIOS[p.name][0] in names:
                problems.append(f"{where(i, p.name)}: {p.name!r} sets {RATIOS[p.name][0]!r}, which is tuned "
                                "too: tune the one or the other")  # fmt: skip
            if p.high >= 1.0:  # the condition it holds is strict
                problems.append(f"{where(i, p.name)}: {p.name}: high = {p.high!r}: a ratio must stay below 1")
        elif v is None:
            problems.append(f"{where(i, p.name)}: {p.name!r} is not a parameter of {t.component} (parameters: "
                            f"{', '.join(variables)})")  # fmt: skip
        elif v.type != "Real":
            problems.append(f"{where(i, p.name)}: {p.name!r} is a {v.type} parameter of {t.component}: only Real "
                            "parameters are tuned (bounds apply to numbers)")  # fmt: skip
    try:
        judged_runs(t, sc)
    except ScenarioError as exc:
        problems.append(
            f"finer = {t.finer!r}: the finer run's step {sc.step:g}/{t.finer} s does not suit {t.base.name}: "
            + "; ".join(exc.problems)
        )
    return problems


def bound_values(t: Tuning, sc, mds) -> dict:
    """The tuned component's parameters as the base scenario runs it: the FMU's defaults (the start values as
    the model description writes them) and what the scenario binds."""
    values = {v.name: v.start for v in mds[t.component].modelVariables if v.causality == "parameter"}
    values.update(sc.parameters.get(t.component, {}))
    return values


def judged_runs(t: Tuning, sc):
    """The scenario variants every candidate is judged on: label -> (scenario, is reference)."""
    runs = {f"cosim h={sc.step:g}": (sc, False)}
    fine = sc.step / t.finer
    runs[f"cosim h={fine:g}"] = (sc.with_changes(step=fine, output_interval=sc.output_interval), False)
    if t.reference:
        runs["reference"] = (sc, True)
    return runs
