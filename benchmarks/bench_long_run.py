"""Long run: the paper scenario's controller on an ISO 8608 class B road at 60 km/h for 1000 s, recording
at 10 ms, with the process's resident memory sampled while it runs. Shows that memory does not grow with
simulated time beyond the recorded results (which stream to disk).

    .venv/bin/python benchmarks/bench_long_run.py [--stop 1000]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from pneucosim.orchestrator.engine import scenario  # noqa: E402
from pneucosim.orchestrator.studies import cosim  # noqa: E402

from benchmarks.common import machine, write  # noqa: E402


def rss_mib() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop", type=float, default=1000.0)
    a = ap.parse_args(argv)
    sc = scenario.load(ROOT / "scenarios" / "iso8608-b-60kmh.toml").with_changes(
        stop_time=a.stop, output_interval=1e-2
    )
    samples = []
    t0 = time.perf_counter()

    def progress(n, total):
        samples.append((n * sc.step, time.perf_counter() - t0, rss_mib()))
        print(
            f"  t = {n * sc.step:7.1f} s simulated, {time.perf_counter() - t0:7.1f} s wall, RSS {rss_mib():6.1f} MiB",
            flush=True,
        )

    with tempfile.TemporaryDirectory() as tmp:
        result = cosim.simulate(sc, out_dir=Path(tmp), progress=progress)
        csv_mib = (Path(tmp) / "results.csv").stat().st_size / 2**20
    tenth = samples[len(samples) // 10]
    growth = samples[-1][2] - tenth[2]
    print(
        f"complete: {result.complete}; RSS at 10 % of the run {tenth[2]:.1f} MiB, at the end {samples[-1][2]:.1f} "
        f"MiB (growth {growth:+.1f} MiB while the results file grew to {csv_mib:.0f} MiB); "
        f"wall {result.metadata['run']['wall_time']:.0f} s"
    )
    path = write(
        "bench_long_run",
        {
            "machine": machine(),
            "stop_time": a.stop,
            "samples": samples,
            "rss_growth_after_10pct_mib": growth,
            "results_csv_mib": csv_mib,
            "complete": result.complete,
            "wall_s": result.metadata["run"]["wall_time"],
        },
    )
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
