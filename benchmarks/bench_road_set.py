"""The cost of a road-set tuning: each case's passive baseline run, and one evaluation of the search's start
candidate (the base's three runs and every case), for the shipped road-set tunings; their budget in
core-hours.

Every run is in this process, one after the other, so the figures are one core's. The start candidate's
score and penalties are printed too: they say what the search would have to improve first.

    .venv/bin/python benchmarks/bench_road_set.py [--tuning roads-proposed] [--repeats 1]
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from pneucosim.orchestrator.studies import cosim, tasks, tune, tune_score  # noqa: E402

from benchmarks.common import machine, write  # noqa: E402

TUNINGS = ("roads-proposed", "roads-lqr")


def start_values(t: tune.Tuning) -> dict:
    """The search's first candidate: each parameter's ``start``, else the base scenario's value."""
    _, mds, params = cosim.load_system(cosim.load(t.base))
    values = {v.name: v.start for v in mds[t.component].modelVariables if v.causality == "parameter"}
    values.update(params.get(t.component, {}))
    return {p.name: (values[p.name] if p.start is None else p.start) for p in t.params}


def measure(name: str) -> dict:
    t = tune.load(ROOT / "scenarios" / "tunings" / f"{name}.toml")
    p = tasks.scenario_payload(t.base)
    baseline: dict = {"base": {}, "case": {}}
    seconds = {}
    for set_, names in (("base", [""]), ("case", [c.name for c in t.cases])):
        for case in names:
            item = {"case": "bench", "kind": "baseline", "set": set_, "name": case, "values": None}
            row = tune_score.evaluate_case(p, item, t)
            if row["status"] != "ok":
                raise SystemExit(f"{name}: the passive run of {case or 'the base'} failed: {row['error']}")
            baseline[set_][case] = row["run"]
            seconds[case or "base"] = row["wall_time"]
    row = tune_score.evaluate(p, {"case": "bench", "values": start_values(t)}, t, baseline)
    if row["status"] != "ok":
        raise SystemExit(f"{name}: the start candidate failed: {row['error']}")
    return {
        "baseline_s": seconds,
        "evaluation_s": row["wall_time"],
        "score": row["score"],
        "penalties": row["penalties"],
        "budget": t.budget,
        "budget_core_hours": t.budget * row["wall_time"] / 3600.0,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tuning", choices=TUNINGS, action="append", help="default: both")
    ap.add_argument("--repeats", type=int, default=1)
    a = ap.parse_args(argv)
    rows = {}
    for name in a.tuning or TUNINGS:
        runs = [measure(name) for _ in range(a.repeats)]
        med = statistics.median(r["evaluation_s"] for r in runs)
        rows[name] = {**runs[0], "evaluation_s": med, "evaluation_runs_s": [r["evaluation_s"] for r in runs],
                      "budget_core_hours": runs[0]["budget"] * med / 3600.0}  # fmt: skip
        r = rows[name]
        print(f"{name}: baseline {sum(r['baseline_s'].values()):.1f} s (slowest: "
              f"{max(r['baseline_s'], key=r['baseline_s'].get)} {max(r['baseline_s'].values()):.1f} s); one "
              f"evaluation {med:.1f} s (median of {a.repeats}); {r['budget']} evaluations = "
              f"{r['budget_core_hours']:.1f} core-hours; start score {r['score']:.4g}", flush=True)  # fmt: skip
        print("  penalties: " + ", ".join(f"{k} {v:.3g}" for k, v in r["penalties"].items() if v), flush=True)
    path = write("bench_road_set", {"machine": machine(), "rows": rows})
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
