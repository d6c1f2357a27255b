"""How ``pneucosim tune`` judges a candidate (``evaluate``, a Dask task) and scores it (``score``); the spec
it judges by is ``tune.py``'s.

**The robust objective.** Each candidate is judged on three runs at once: the co-simulation at the scenario's
step, the co-simulation at a four times finer step, and the monolithic reference. Its score is the worst RMS
body acceleration of the three, plus penalties: ``10 x`` each constraint's excess (max RTF < 1, max |RSD| < 1
after 0.5 s, the ``theta_G`` guard active in less than 5 % of the time, no PPF violation) and ``10 x`` the
excess of the spread between the three runs over 3 %; the adaptation constraint applies to the one
controller that adapts ``theta_G``, the proposed one. A tuning cannot win through coupling error: what the
co-simulation gains by it, the finer step and the reference do not.
"""

from __future__ import annotations

import functools
import operator
import time

from . import cosim, metrics, reference
from .tasks import materialise
from .tune import Tuning, judged_runs
from .tune_design import fmu_values


def evaluate(p: dict, case: dict, t: Tuning) -> dict:
    """One candidate, anywhere (a Dask task): its runs' metrics and score; never raises."""
    t0 = time.perf_counter()
    row = {"case": case["case"], **case["values"], "status": "failed", "error": "", "score": None}
    try:
        sc = cosim.load(materialise(p), build=False)
        params = {k: dict(v) for k, v in sc.parameters.items()}
        bound = params.setdefault(t.component, {})
        bound.update(fmu_values(case["values"], bound))
        adapts = bound.get("variant", "proposed") == "proposed"  # the one variant that adapts theta_G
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
        for label, (s, is_ref) in judged_runs(t, sc).items():
            if is_ref:
                r = reference.simulate(s, max_steps=t.max_reference_steps)
            else:
                r = cosim.simulate(s, build=False)
            m = metrics.compute(r.signals)
            m["complete"] = r.complete
            after = r.signals["time"] >= t.settle
            m["max_abs_rsd_settled"] = float(abs(r.signals["plant.RSD"][after]).max()) if after.any() else 0.0
            m["guard_fraction"] = _guard_fraction(r.signals)
            m["adaptation"] = _adaptation(r.signals) if adapts else None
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
        # a controller without the theta_G adaptation (the baselines) has none to move
        "adaptation": _sum(
            max(0.0, t.min_adaptation - r.get("adaptation", 0.0))
            for r in runs.values()
            if r.get("adaptation", 0.0) is not None
        ),
    }
    return worst + 10.0 * _sum(pen.values()), pen
