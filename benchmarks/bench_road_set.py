"""The cost of a road-set tuning: each case's passive baseline run, and one evaluation of the search's start
candidate (the base's three runs and every case), for the shipped road-set tunings; their budget in
core-hours. Each on the loop of the shipped files (the pythonfmu FMUs) and on the native loop: a copy of the
base whose system is ``paper-loop-native.ssd``, as the fair LQR was tuned (the row ``NAME native``, with
whether it gives the same score and baseline to the bit).

Every run is in this process, one after the other, so the figures are one core's. The start candidate's
score and penalties are printed too: they say what the search would have to improve first.

    .venv/bin/python benchmarks/bench_road_set.py [--tuning roads-proposed] [--loop native] [--repeats 1]
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from pneucosim.orchestrator.studies import cosim, tasks, tune, tune_score  # noqa: E402

from benchmarks.common import machine, write  # noqa: E402

TUNINGS = ("roads-proposed", "roads-lqr")
LOOPS = ("python", "native")


def start_values(t: tune.Tuning) -> dict:
    """The search's first candidate: each parameter's ``start``, else the base scenario's value."""
    _, mds, params = cosim.load_system(cosim.load(t.base))
    values = {v.name: v.start for v in mds[t.component].modelVariables if v.causality == "parameter"}
    values.update(params.get(t.component, {}))
    return {p.name: (values[p.name] if p.start is None else p.start) for p in t.params}


def on_native_loop(t: tune.Tuning, folder: Path) -> tune.Tuning:
    """``t`` with its base copied into ``folder``, the copy's system the native loop's."""
    text = t.base.read_text()
    shipped = 'system = "paper-loop.ssd"'
    if shipped not in text:
        raise SystemExit(f"{t.base}: expected {shipped} to swap for the native loop")
    base = folder / t.base.name
    base.write_text(text.replace(shipped, f'system = "{ROOT / "scenarios" / "paper-loop-native.ssd"}"'))
    return dataclasses.replace(t, base=base)


def measure(name: str, loop: str) -> dict:
    t = tune.load(ROOT / "scenarios" / "tunings" / f"{name}.toml")
    if loop == "native":
        with tempfile.TemporaryDirectory() as folder:
            return _measure(on_native_loop(t, Path(folder)))
    return _measure(t)


def _measure(t: tune.Tuning) -> dict:
    p = tasks.scenario_payload(t.base)
    baseline: dict = {"base": {}, "case": {}}
    seconds = {}
    for set_, names in (("base", [""]), ("case", [c.name for c in t.cases])):
        for case in names:
            item = {"case": "bench", "kind": "baseline", "set": set_, "name": case, "values": None}
            row = tune_score.evaluate_case(p, item, t)
            if row["status"] != "ok":
                raise SystemExit(f"{t.base}: the passive run of {case or 'the base'} failed: {row['error']}")
            baseline[set_][case] = row["run"]
            seconds[case or "base"] = row["wall_time"]
    row = tune_score.evaluate(p, {"case": "bench", "values": start_values(t)}, t, baseline)
    if row["status"] != "ok":
        raise SystemExit(f"{t.base}: the start candidate failed: {row['error']}")
    return {
        "baseline": baseline,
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
    ap.add_argument("--loop", choices=LOOPS, action="append", help="default: both")
    ap.add_argument("--repeats", type=int, default=1)
    a = ap.parse_args(argv)
    rows, baselines = {}, {}
    for name in a.tuning or TUNINGS:
        for loop in a.loop or LOOPS:
            key = name if loop == "python" else f"{name} {loop}"
            runs = [measure(name, loop) for _ in range(a.repeats)]
            med = statistics.median(r["evaluation_s"] for r in runs)
            baselines[key] = runs[0].pop("baseline")
            rows[key] = r = {**runs[0], "evaluation_s": med, "evaluation_runs_s": [x["evaluation_s"] for x in runs],
                             "budget_core_hours": runs[0]["budget"] * med / 3600.0}  # fmt: skip
            if key != name and name in rows:  # against the pythonfmu loop's row of this run
                r["same_bits"] = r["score"] == rows[name]["score"] and baselines[key] == baselines[name]
                r["speed_up"] = rows[name]["evaluation_s"] / med
            report(key, r, a.repeats)
    path = write("bench_road_set", {"machine": machine(), "rows": rows})
    print(f"wrote {path}")
    differ = [k for k, r in rows.items() if r.get("same_bits") is False]
    if differ:  # the docs say the native loop scores a candidate as the pythonfmu one does
        print(f"error: not the pythonfmu loop's score and baseline, to the bit: {', '.join(differ)}")
        return 1
    return 0


def report(key: str, r: dict, repeats: int) -> None:
    base = r["baseline_s"]
    print(f"{key}: baseline {sum(base.values()):.1f} s (slowest: {max(base, key=base.get)} "
          f"{max(base.values()):.1f} s); one evaluation {r['evaluation_s']:.1f} s (median of {repeats}); "
          f"{r['budget']} evaluations = {r['budget_core_hours']:.1f} core-hours; start score {r['score']:.4g}",
          flush=True)  # fmt: skip
    print("  penalties: " + ", ".join(f"{k} {v:.3g}" for k, v in r["penalties"].items() if v), flush=True)
    if "same_bits" in r:
        print(f"  {r['speed_up']:.2f}x the pythonfmu loop's speed; the same score and baseline to the bit: "
              f"{r['same_bits']}", flush=True)  # fmt: skip


if __name__ == "__main__":
    sys.exit(main())
