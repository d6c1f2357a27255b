"""Wall time, real-time factor and peak memory of ``pneucosim run scenarios/paper-sine.toml`` and of
``pneucosim reference`` on the same scenario, each in a fresh process (medians over repeats).

    .venv/bin/python benchmarks/bench_scenario.py [--repeats 3] [--scenario scenarios/paper-sine.toml]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from pneucosim.orchestrator import scenario  # noqa: E402

from benchmarks.common import machine, write  # noqa: E402

CHILD = """
import resource, sys, time
from pneucosim.orchestrator.cli import main
t = time.perf_counter()
code = main(sys.argv[1:])
wall = time.perf_counter() - t
print(f"BENCH {wall!r} {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss!r} {code}")
"""


def measure(args: list[str]) -> tuple[float, float]:
    out = subprocess.run(
        [sys.executable, "-c", CHILD, *args], capture_output=True, text=True, cwd=ROOT, check=True
    )
    line = next(x for x in out.stdout.splitlines() if x.startswith("BENCH"))
    _, wall, rss, code = line.split()
    if code != "0":
        raise RuntimeError(f"{args} exited {code}: {out.stderr[-2000:]}")
    return float(wall), int(rss) / 1024.0  # ru_maxrss is in KiB on Linux


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--scenario", default="scenarios/paper-sine.toml")
    a = ap.parse_args(argv)
    sc = scenario.load(ROOT / a.scenario)
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for label, cmd in (
            ("pneucosim run", ["run", a.scenario, "--out", f"{tmp}/run", "--quiet", "--overwrite"]),
            ("pneucosim reference", ["reference", a.scenario, "--out", f"{tmp}/ref", "--overwrite"]),
        ):
            samples = [measure(cmd) for _ in range(a.repeats)]
            walls, rss = [s[0] for s in samples], [s[1] for s in samples]
            med = statistics.median(walls)
            rows[label] = {
                "wall_s": walls,
                "median_wall_s": med,
                "real_time_factor": sc.stop_time / med,
                "peak_rss_mib": max(rss),
            }
            print(
                f"{label:<22} {med:7.2f} s  real-time factor {sc.stop_time / med:6.2f}x  peak RSS "
                f"{max(rss):6.0f} MiB   (median of {a.repeats}; wall inside the process, FMU build excluded)",
                flush=True,
            )
    path = write(
        "bench_scenario",
        {
            "machine": machine(),
            "scenario": a.scenario,
            "simulated_s": sc.stop_time,
            "rows": rows,
            "started": time.strftime("%Y-%m-%d %H:%M:%S"),
        },
    )
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
