"""How ``pneucosim tune`` judges a candidate (``evaluate``, a Dask task) and scores it (``score``); the spec
it judges by is ``tune.py``'s.

**The robust objective.** Each candidate is judged on three runs at once: the co-simulation at the scenario's
step, the co-simulation at a four times finer step, and the monolithic reference. Its score is the worst RMS
body acceleration of the three, plus penalties: ``10 x`` each constraint's excess (max RTF < 1, max |RSD| < 1
after 0.5 s, the ``theta_G`` guard active in less than 5 % of the time, no PPF violation) and ``10 x`` the
excess of the spread between the three runs over 3 %, and where the tuning sets ``max_base_rms``, ``10 x``
the worst RMS's relative excess over that bar; the adaptation constraint applies to the one controller that
adapts ``theta_G``, the proposed one. A tuning cannot win through coupling error: what the
co-simulation gains by it, the finer step and the reference do not.
"""

from __future__ import annotations

import functools
import operator
import time

from . import cosim, metrics, reference
from .limits import COUNT_KEYS as LIMIT_KEYS
from .tasks import materialise
from .tune import Tuning, judged_runs
from .tune_design import fmu_values

#: what a run's judgement keeps of its metrics
RUN_KEYS = ("rms_acceleration", "max_rtf", "max_abs_rsd_settled", "guard_fraction", "adaptation",
            "ppf_violations", "complete")  # fmt: skip
#: the controller's counters every judged run records beside the scenario's outputs
COUNTERS = ("controller.guard_active_time", "controller.ppf_violations", "controller.thetaG_norm")


def evaluate(p: dict, case: dict, t: Tuning, baseline: dict | None = None) -> dict:
    """One candidate, anywhere (a Dask task): its runs' metrics and score; never raises. ``baseline``: the
    passive runs of a tuning with a road set (``evaluate_case``), which its score measures against."""
    t0 = time.perf_counter()
    row = {"case": case["case"], **case["values"], "status": "failed", "error": "", "score": None}
    try:
        base = cosim.load(materialise(p), build=False)
        sc = bind(t, base, case["values"])
        # the one variant that adapts theta_G
        adapts = sc.parameters.get(t.component, {}).get("variant", "proposed") == "proposed"
        row["runs"] = {
            label: judge(t, s, is_ref, adapts, limits=bool(t.cases))
            for label, (s, is_ref) in judged_runs(t, sc).items()
        }
        if t.cases:
            row["cases"] = {c.name: judge(t, bind(t, c.scenario(base), case["values"]), c.run == "reference",
                                          adapts, limits=True) for c in t.cases}  # fmt: skip
        row["score"], row["penalties"] = score(t, row["runs"], row.get("cases"), baseline)
        row["status"] = "ok"
    except Exception as exc:  # a candidate that breaks the loop is data: the worst score
        row["error"] = " ".join(str(exc).split())[:500]
    row["wall_time"] = time.perf_counter() - t0
    return row


def evaluate_case(p: dict, item: dict, t: Tuning) -> dict:
    """One case of a tuning's road set (a Dask task), never raising: ``item["name"]`` of the cases or
    held-out cases (``item["set"]``; ``"base"``: the base scenario) with ``item["values"]`` bound, or with
    the controller passive where those are None (its baseline). The base's baseline is its reference (its
    co-simulation where the tuning has none)."""
    t0 = time.perf_counter()
    row = {"case": item["case"], "kind": item["kind"], "set": item["set"], "name": item["name"],
           "status": "failed", "error": ""}  # fmt: skip
    try:
        base = cosim.load(materialise(p), build=False)
        if item["set"] == "base":
            sc, is_ref = base, t.reference
        else:
            c = next(
                c
                for c in getattr(t, "cases" if item["set"] == "case" else "held_out")
                if c.name == item["name"]
            )
            sc, is_ref = c.scenario(base), c.run == "reference"
        values = item["values"]
        sc = bind(t, sc, values) if values is not None else bind(t, sc, {}, passive=True)
        adapts = (
            values is not None and sc.parameters.get(t.component, {}).get("variant", "proposed") == "proposed"
        )
        row["run"] = judge(t, sc, is_ref, adapts, limits=True)
        row["status"] = "ok" if row["run"]["complete"] else "failed"
    except Exception as exc:  # data, as a candidate's error is
        row["error"] = " ".join(str(exc).split())[:500]
    row["wall_time"] = time.perf_counter() - t0
    return row


def bind(t: Tuning, sc, values: dict, *, passive: bool = False):
    """``sc`` with the tuned component's ``values`` bound over what the scenario binds (``passive``: the
    controller passive instead) and the controller's counters recorded."""
    params = {k: dict(v) for k, v in sc.parameters.items()}
    bound = params.setdefault(t.component, {})
    if passive:
        bound["variant"] = "passive"
    else:
        bound.update(fmu_values(values, bound))
    record = tuple(dict.fromkeys((*sc.record, *COUNTERS)))
    return sc.with_changes(parameters=params, record=record)


def judge(t: Tuning, s, is_ref: bool, adapts: bool, *, limits: bool = False) -> dict:
    """One run of scenario ``s`` (the reference where ``is_ref``) as a tuning judges it: ``RUN_KEYS``, and
    with ``limits`` the counts of the physical-limit events and the recorded samples they are counted of."""
    if is_ref:
        r = reference.simulate(s, max_steps=t.max_reference_steps)
    else:
        r = cosim.simulate(s, build=False)
    m = metrics.compute(r.signals, limits=r.metadata.get("limits") if limits else None)
    m["complete"] = r.complete
    after = r.signals["time"] >= t.settle
    m["max_abs_rsd_settled"] = float(abs(r.signals["plant.RSD"][after]).max()) if after.any() else 0.0
    m["guard_fraction"] = _guard_fraction(r.signals)
    m["adaptation"] = _adaptation(r.signals) if adapts else None
    out = {k: m.get(k) for k in RUN_KEYS}
    if limits:
        out.update({k: m.get(k, 0) for k in LIMIT_KEYS})
        out["samples"] = int(len(r.signals["time"]))
    if not r.complete:
        out["error"] = r.error
    return out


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


def score(
    t: Tuning, runs: dict, cases: dict | None = None, baseline: dict | None = None
) -> tuple[float, dict]:
    """The robust score of a candidate's runs (lower is better) and its penalties; with a road set, over its
    ``cases`` too, measured against the passive ``baseline`` (``road_score``)."""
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
        # a controller without the theta_G adaptation (the baselines) has none to move
        "adaptation": _sum(
            max(0.0, t.min_adaptation - r.get("adaptation", 0.0))
            for r in runs.values()
            if r.get("adaptation", 0.0) is not None
        ),
    }
    if t.max_base_rms is not None:  # (a key only where there is a bar: the logs of other tunings unchanged)
        pen["base_bar"] = max(0.0, worst - t.max_base_rms) / t.max_base_rms
    if not t.cases:
        return worst + 10.0 * _sum(pen.values()), pen
    return road_score(t, runs, cases or {}, baseline, pen)


def road_score(t: Tuning, runs: dict, cases: dict, baseline: dict, pen: dict) -> tuple[float, dict]:
    """The score over a road set: the mean over the base and the cases of the RMS body acceleration relative
    to the passive car's on the same road (the base's worst of its runs), plus ``10 x`` the penalties: the
    base's (``score``), each case's guard above ``max_guard_fraction``, each ratio above 1 (worse than
    passive), and each physical-limit event of a kind the passive car has none of on that road: ``0.1`` plus
    the fraction of the run's samples in it. A limit the passive car reaches too is the road's doing."""
    if not all(c["complete"] and c["rms_acceleration"] is not None for c in cases.values()):
        return FAILED, {"failed": 1.0}
    passive = {"base": baseline["base"][""], **baseline["case"]}
    judged = {"base": {**max(runs.values(), key=lambda r: r["rms_acceleration"]),
                       **{k: max(r[k] / r["samples"] for r in runs.values()) for k in LIMIT_KEYS}}}  # fmt: skip
    judged.update({n: {**c, **{k: c[k] / c["samples"] for k in LIMIT_KEYS}} for n, c in cases.items()})
    ratios = [judged[n]["rms_acceleration"] / passive[n]["rms_acceleration"] for n in judged]
    pen = {
        **pen,
        "case_guard": _sum(max(0.0, c["guard_fraction"] - t.max_guard_fraction) for c in cases.values()),
        "passive": _sum(max(0.0, q - 1.0) for q in ratios),
        "limits": _sum(
            0.1 + judged[n][k] for n in judged for k in LIMIT_KEYS if judged[n][k] > 0 and not passive[n][k]
        ),
    }
    return _sum(ratios) / len(ratios) + 10.0 * _sum(pen.values()), pen
