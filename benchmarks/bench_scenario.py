"""Wall time, real-time factor and peak memory of ``pneucosim run scenarios/paper-sine.toml`` and of
``pneucosim reference`` on the same scenario, each in a fresh process (medians over repeats).

Each command is timed three ways: the whole process (interpreter start to exit, as a user waits for it), the
same without its figures (``report.figures``, timed apart inside the process), and the simulation alone
(the stepping loop of ``run``, the solver of ``reference``, from ``metadata.json``).

    .venv/bin/python benchmarks/bench_scenario.py [--repeats 3] [--scenario scenarios/paper-sine.toml]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from pneucosim.orchestrator.studies import cosim  # noqa: E402

from benchmarks.common import machine, write  # noqa: E402

CHILD = """
import resource, sys, time
from pneucosim.orchestrator.studies import report
figures = report.figures
spent = [0.0]
def timed(*args, **kwargs):
    t = time.perf_counter()
    try:
        return figures(*args, **kwargs)
    finally:
        spent[0] += time.perf_counter() - t
report.figures = timed
from pneucosim.orchestrator.cli import main
code = main(sys.argv[1:])
print(f"BENCH {spent[0]!r} {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss!r} {code}")
"""


def measure(args: list[str], out: Path) -> dict:
    """One command in a fresh interpreter: whole wall, figures, simulation [s] and peak RSS [MiB]."""
    t = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-c", CHILD, *args], capture_output=True, text=True, cwd=ROOT, check=True
    )
    whole = time.perf_counter() - t
    line = next(x for x in proc.stdout.splitlines() if x.startswith("BENCH"))
    _, figures, rss, code = line.split()
    if code != "0":
        raise RuntimeError(f"{args} exited {code}: {proc.stderr[-2000:]}")
    meta = json.loads((out / "metadata.json").read_text())
    sim = meta["run"].get("loop_wall_time") or meta.get("reference", {}).get("wall_time")
    return {
        "whole_s": whole,
        "figures_s": float(figures),
        "without_figures_s": whole - float(figures),
        "simulation_s": sim,
        "peak_rss_mib": int(rss) / 1024.0,  # ru_maxrss is in KiB on Linux
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--scenario", default="scenarios/paper-sine.toml")
    a = ap.parse_args(argv)
    sc = cosim.load(ROOT / a.scenario)
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for label, kind in (("pneucosim run", "run"), ("pneucosim reference", "reference")):
            out = Path(tmp) / kind
            cmd = [kind, a.scenario, "--out", str(out), "--overwrite"] + (
                ["--quiet"] if kind == "run" else []
            )
            samples = [measure(cmd, out) for _ in range(a.repeats)]
            row = {"runs": samples, "peak_rss_mib": max(s["peak_rss_mib"] for s in samples)}
            for key in ("whole_s", "figures_s", "without_figures_s", "simulation_s"):
                med = statistics.median(s[key] for s in samples)
                row[key] = med
                if key != "figures_s":
                    row[key.replace("_s", "_real_time_factor")] = sc.stop_time / med
            rows[label] = row
            print(
                f"{label:<20} whole {row['whole_s']:5.2f} s ({row['whole_real_time_factor']:5.1f}x), "
                f"without figures {row['without_figures_s']:5.2f} s ({row['without_figures_real_time_factor']:5.1f}x), "
                f"simulation {row['simulation_s']:5.2f} s ({row['simulation_real_time_factor']:5.1f}x), "
                f"figures {row['figures_s']:4.2f} s, peak RSS {row['peak_rss_mib']:4.0f} MiB",
                flush=True,
            )
        print(f"(medians of {a.repeats} fresh processes each; FMU build excluded)")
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
