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

**The robust objective.** Each candidate is judged on three runs at once: the co-simulation at the scenario's
step, the co-simulation at a four times finer step, and the monolithic reference. Its score is the worst RMS
body acceleration of the three, plus penalties: ``10 x`` each constraint's excess (max RTF < 1, max |RSD| < 1
after 0.5 s, the ``theta_G`` guard active in less than 5 % of the time, no PPF violation) and ``10 x`` the
excess of the spread between the three runs over 3 %. A tuning cannot win through coupling error: what the
co-simulation gains by it, the finer step and the reference do not.

**The optimiser** is ``scipy.optimize.differential_evolution`` (already a dependency: a population method
that needs no gradients, copes with the rough landscape a saturating valve makes, and evaluates a whole
population at once, which is what Dask workers want). It is seeded, so the same spec proposes the same
candidates in the same order: every finished evaluation is appended to ``evaluations.jsonl``, and a
re-run into the same ``--out`` replays the search, reading what is done instead of running it (resume).
"""

from __future__ import annotations

import functools
import math
import operator
import time
from dataclasses import dataclass, field
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from ..engine.errors import ScenarioError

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
}


@dataclass(frozen=True)
class Param:
    name: str
    low: float
    high: float
    log: bool

    def value(self, u: float) -> float:
        """The parameter at ``u`` in [0, 1] of its range."""
        if self.log:
            return math.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low)))
        return self.low + u * (self.high - self.low)


@dataclass(frozen=True)
class Tuning:
    base: Path
    params: tuple
    budget: int = 200
    seed: int = 1
    component: str = "controller"
    finer: int = 4  #: the second co-simulation's step is the scenario's divided by this
    reference: bool = True
    max_rtf: float = 1.0
    max_abs_rsd: float = 1.0
    settle: float = 0.5  #: [s] RSD counts from here
    max_guard_fraction: float = 0.05
    max_spread: float = 0.03  #: largest relative spread of the runs' RMS acceleration before a penalty
    #: the theta_G adaptation must move |theta_G| by at least this fraction of its start in every run: a
    #: tuning may not win by freezing the adaptation (0 turns the constraint off)
    min_adaptation: float = 0.05
    #: a candidate whose reference needs more DOP853 steps fails (a chattering loop can take 10^8): a limit
    #: of work, not of time, so that a tuning proposes the same candidates on every machine; the shipped
    #: scenarios need at most about 30 000
    max_reference_steps: int = 250_000
    path: Path | None = field(default=None, compare=False)

    def population(self) -> int:
        """Candidates per generation (differential evolution: a multiple of the number of parameters)."""
        return max(4, min(8 * len(self.params), self.budget // 2))


def _param(name: str, spec: dict | None, where: str) -> Param:
    spec = dict(spec or {})
    if name not in BOUNDS and not {"low", "high"} <= set(spec):
        raise ScenarioError(where, [f"{name!r}: no default bounds; give low and high (tunable by default: "
                                    f"{', '.join(sorted(BOUNDS))})"])  # fmt: skip
    low, high, log = BOUNDS.get(name, (None, None, False))
    low, high, log = float(spec.get("low", low)), float(spec.get("high", high)), bool(spec.get("log", log))
    if not (math.isfinite(low) and math.isfinite(high) and low < high) or (log and low <= 0):
        raise ScenarioError(where, [f"{name}: bounds [{low!r}, {high!r}]{' (log)' if log else ''} are empty"])
    return Param(name, low, high, log)


def from_command_line(scenario: str, params: str, budget: int, seed: int) -> Tuning:
    names = [n.strip() for n in params.split(",") if n.strip()]
    if not names or len(set(names)) != len(names):
        raise ScenarioError("--params", [f"{params!r}: a comma-separated list of distinct parameter names"])
    return _checked(Tuning(Path(scenario), tuple(_param(n, None, "--params") for n in names), budget, seed))


def load(path) -> Tuning:
    """A tuning spec file (TOML)."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ScenarioError(path, [str(exc)]) from exc
    allowed = {"base", "budget", "seed", "param", "finer", "reference", "max_spread", "max_guard_fraction"}
    allowed |= {"min_adaptation", "max_reference_steps"}
    unknown = sorted(set(data) - allowed)
    if unknown or "base" not in data or not data.get("param"):
        raise ScenarioError(path, [f"keys {unknown} unknown (allowed: {sorted(allowed)})"] if unknown else
                            ["needs base = \"scenario.toml\" and at least one [[param]] with a name"])  # fmt: skip
    params = tuple(_param(p.get("name", ""), p, str(path)) for p in data["param"])
    kw = {k: data[k] for k in sorted(allowed - {"base", "param"}) if k in data}
    return _checked(Tuning((path.parent / data["base"]).resolve(), params, path=path, **kw))


def _checked(t: Tuning) -> Tuning:
    from ..engine import scenario
    from . import cosim

    if not isinstance(t.budget, int) or t.budget < 4:
        raise ScenarioError("--budget", [f"{t.budget!r}: must be an integer >= 4"])
    if not isinstance(t.seed, int) or isinstance(t.seed, bool) or not 0 <= t.seed < 2**32:
        # the optimiser's generator takes 32 bits: a larger seed would be folded onto a smaller one unseen
        raise ScenarioError(t.path or "--seed", [f"seed = {t.seed!r}: must be an integer in [0, 4294967295]"])
    if not isinstance(t.max_reference_steps, int) or t.max_reference_steps < 1000:
        where = t.path or "max_reference_steps"
        raise ScenarioError(
            where, [f"max_reference_steps = {t.max_reference_steps!r}: must be an integer >= 1000"]
        )
    sc = scenario.load(t.base)
    _, mds, _ = cosim.load_system(sc)
    known = {v.name for v in mds[t.component].modelVariables if v.causality == "parameter"}
    bad = [p.name for p in t.params if p.name not in known]
    if bad:
        raise ScenarioError("--params", [f"{n!r} is not a parameter of {t.component}" for n in bad])
    return t


def _runs(t: Tuning, sc):
    """The scenario variants every candidate is judged on: label -> (scenario, is reference)."""
    runs = {f"cosim h={sc.step:g}": (sc, False)}
    fine = sc.step / t.finer
    runs[f"cosim h={fine:g}"] = (sc.with_changes(step=fine, output_interval=sc.output_interval), False)
    if t.reference:
        runs["reference"] = (sc, True)
    return runs


def evaluate(p: dict, case: dict, t: Tuning) -> dict:
    """One candidate, anywhere (a Dask task): its runs' metrics and score; never raises."""
    from ..engine import scenario
    from . import cosim, metrics, reference
    from .tasks import materialise

    t0 = time.perf_counter()
    row = {"case": case["case"], **case["values"], "status": "failed", "error": "", "score": None}
    try:
        sc = scenario.load(materialise(p))
        params = {k: dict(v) for k, v in sc.parameters.items()}
        params.setdefault(t.component, {}).update(case["values"])
        record = tuple(
            dict.fromkeys(
                (
                    *sc.record,
                    "controller.guard_active_time",
                    "controller.ppf_violations",
                    "controller.thetaG_norm",
                )
            )
        )
        sc = sc.with_changes(parameters=params, record=record)
        runs = {}
        for label, (s, is_ref) in _runs(t, sc).items():
            if is_ref:
                r = reference.simulate(s, max_steps=t.max_reference_steps)
            else:
                r = cosim.simulate(s, build=False)
            m = metrics.compute(r.signals)
            m["complete"] = r.complete
            after = r.signals["time"] >= t.settle
            m["max_abs_rsd_settled"] = float(abs(r.signals["plant.RSD"][after]).max()) if after.any() else 0.0
            m["guard_fraction"] = _guard_fraction(r.signals)
            m["adaptation"] = _adaptation(r.signals)
            runs[label] = {k: m.get(k) for k in ("rms_acceleration", "max_rtf", "max_abs_rsd_settled",
                                                  "guard_fraction", "adaptation", "ppf_violations",
                                                  "complete")}  # fmt: skip
            if not r.complete:
                runs[label]["error"] = r.error
        row["runs"] = runs
        row["score"], row["penalties"] = score(t, runs)
        row["status"] = "ok"
    except Exception as exc:  # a candidate that breaks the loop is data: the worst score
        row["error"] = " ".join(str(exc).split())[:500]
    row["wall_time"] = time.perf_counter() - t0
    return row


def _guard_fraction(signals) -> float:
    """Fraction of the run's time with the ``theta_G`` guard active (the controller's own counter)."""
    g, time_ = signals["controller.guard_active_time"], signals["time"]
    duration = float(time_[-1] - time_[0]) if len(time_) > 1 else 0.0
    return float(g[-1]) / duration if duration > 0 else 0.0


def _adaptation(signals) -> float:
    """How far the theta_G adaptation moved: max |(|theta_G(t)| - |theta_G(0)|)| / |theta_G(0)|."""
    th = signals["controller.thetaG_norm"]
    return float(max(abs(v - th[0]) for v in th) / th[0]) if len(th) and th[0] > 0 else 0.0


#: score of a candidate whose runs fail: worse than any loop that runs
FAILED = 1e3


def _sum(values) -> float:
    """Left to right from 0.0, on every CPython: the builtin ``sum()`` of floats is compensated from 3.12 on,
    so a score (and the search that follows it) would depend on the Python minor."""
    return functools.reduce(operator.add, values, 0.0)


def score(t: Tuning, runs: dict) -> tuple[float, dict]:
    """The robust score of a candidate's runs (lower is better) and its penalties."""
    if not all(r["complete"] and r["rms_acceleration"] is not None for r in runs.values()):
        return FAILED, {"failed": 1.0}
    rms = [r["rms_acceleration"] for r in runs.values()]
    worst = max(rms)
    pen = {
        "rtf": _sum(max(0.0, r["max_rtf"] - t.max_rtf) for r in runs.values()),
        "rsd": _sum(max(0.0, r["max_abs_rsd_settled"] - t.max_abs_rsd) for r in runs.values()),
        "guard": _sum(max(0.0, r["guard_fraction"] - t.max_guard_fraction) for r in runs.values()),
        "ppf": float(sum(1 for r in runs.values() if r["ppf_violations"])),
        "spread": max(0.0, (max(rms) - min(rms)) / min(rms) - t.max_spread) if min(rms) > 0 else 1.0,
        "adaptation": _sum(max(0.0, t.min_adaptation - r.get("adaptation", 0.0)) for r in runs.values()),
    }
    return worst + 10.0 * _sum(pen.values()), pen
