"""Tuning throughput (evaluations per minute) with 1 and 2 Dask worker processes, and their ratio.

Each evaluation is the robust objective's three runs (co-simulation at h and h/4, the reference) of the
paper scenario shortened to ``--stop`` seconds. The cluster is started and warmed before timing; each
measurement is a fresh tuning folder on the warm cluster.

    .venv/bin/python benchmarks/bench_tune.py [--stop 2.0] [--budget 16] [--repeats 3]
"""

from __future__ import annotations

import argparse
import re
import statistics
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from pneucosim.orchestrator.studies import tune, tune_search  # noqa: E402

from benchmarks.common import machine, on_warm_cluster, write  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop", type=float, default=2.0)
    ap.add_argument("--budget", type=int, default=16)
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args(argv)
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) / "short.toml"
        text = (ROOT / "scenarios" / "paper-sine.toml").read_text()
        text = text.replace(
            'system = "paper-loop.ssd"', f'system = "{ROOT / "scenarios" / "paper-loop.ssd"}"'
        )
        text = re.sub(r"^step = .*$", "step = 1e-3", text, flags=re.M)  # a tuning's base runs at 1 ms
        base.write_text(text.replace("stop_time = 10.0", f"stop_time = {a.stop}"))
        t = tune.from_command_line(str(base), "k1,k2,omegaG,guard_fraction", a.budget, 1)
        for workers in (1, 2):
            done = {}

            def run(address, r, workers=workers, done=done):
                folder = _folder(tmp, workers, r)
                done["evaluations"] = tune_search.run(t, folder, scheduler=address, quiet=True)["evaluations"]

            startup, times = on_warm_cluster(workers, run, a.repeats)
            evaluations = done["evaluations"]
            med = statistics.median(times)
            rows[workers] = {
                "cluster_startup_s": startup,
                "runs_s": times,
                "median_s": med,
                "evaluations": evaluations,
                "evaluations_per_minute": 60.0 * evaluations / med,
            }
            print(
                f"{workers} worker(s): {60.0 * evaluations / med:6.1f} evaluations/min ({evaluations} of "
                f"{a.stop} s in {med:.2f} s, median of {a.repeats}; cluster start-up {startup:.1f} s)",
                flush=True,
            )
    ratio = rows[2]["evaluations_per_minute"] / rows[1]["evaluations_per_minute"]
    print(f"speed-up 2 vs 1 worker: {ratio:.2f}x")
    path = write(
        "bench_tune", {"machine": machine(), "stop_time": a.stop, "rows": rows, "speedup_2_vs_1": ratio}
    )
    print(f"wrote {path}")
    return 0


def _folder(tmp: str, workers: int, run) -> Path:
    path = Path(tmp) / f"w{workers}-{run}"
    path.mkdir()
    return path


if __name__ == "__main__":
    sys.exit(main())
