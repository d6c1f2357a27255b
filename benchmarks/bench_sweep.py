"""Sweep throughput (cases per minute) with 1 and 2 Dask worker processes on this machine, and their ratio.
The cluster is started before timing (its start-up is reported separately); the first run on a fresh
cluster warms each worker (imports, FMU cache), so each measurement is a fresh sweep folder on a warm cluster.

    .venv/bin/python benchmarks/bench_sweep.py [--stop 2.0] [--repeats 3]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from pneucosim.orchestrator.studies import sweep as sw  # noqa: E402

from benchmarks.common import machine, on_warm_cluster, write  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop", type=float, default=2.0)
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args(argv)
    base = sw.load(ROOT / "scenarios" / "sweep-mass-road.toml")
    sweep = base.__class__(**{**base.__dict__, "stop_time": a.stop})
    n = len(sweep.cases())
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for workers in (1, 2):
            startup, times = on_warm_cluster(
                workers,
                lambda address, r, w=workers: sw.run(sweep, Path(tmp) / f"w{w}-{r}", scheduler=address),
                a.repeats,
            )
            med = statistics.median(times)
            rows[workers] = {
                "cluster_startup_s": startup,
                "runs_s": times,
                "median_s": med,
                "cases_per_minute": 60.0 * n / med,
            }
            print(
                f"{workers} worker(s): {60.0 * n / med:6.1f} cases/min ({n} cases of {a.stop} s in {med:.2f} s, "
                f"median of {a.repeats}; cluster start-up {startup:.1f} s)",
                flush=True,
            )
    ratio = rows[2]["cases_per_minute"] / rows[1]["cases_per_minute"]
    print(f"speed-up 2 vs 1 worker: {ratio:.2f}x")
    path = write(
        "bench_sweep",
        {"machine": machine(), "cases": n, "stop_time": a.stop, "rows": rows, "speedup_2_vs_1": ratio},
    )
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
