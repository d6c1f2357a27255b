"""Long runs: the peak memory of the whole ``pneucosim run`` and ``pneucosim reference`` commands (stepping or
solving, metrics, figures, report and its passive baseline) on the paper scenario (tuned gains) for 30 s and
for 300 s, each in a fresh process; and, with ``--stepping``, the resident memory sampled while a 1000 s run
steps.

The peaks are the child's ``ru_maxrss`` (``os.wait4``: that process alone, its own peak, not the largest
child this script ever had). The acceptance of issue 24 item 6: the 300 s command peaks at most 20 % above
the 30 s one.

    .venv/bin/python benchmarks/bench_long_run.py [--stops 30,300] [--commands run,reference] [--repeats 1]
                                                  [--scenario scenarios/paper-sine-tuned.toml]
    .venv/bin/python benchmarks/bench_long_run.py --stepping [--stop 1000]
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from benchmarks.common import machine, write  # noqa: E402

#: the paper scenario with the tuned gains: the Table 2 ones (paper-sine.toml) break the plant's pressure
#: bound at t = 60.5 s, which would end a 300 s run early
SCENARIO = ROOT / "scenarios" / "paper-sine-tuned.toml"
#: the acceptance: the long command's peak over the short one's
LIMIT = 1.2


def scenario_copy(folder: Path, stop: float, scenario: Path = SCENARIO) -> Path:
    """``scenario`` with ``stop_time = stop``, its system an absolute path, written into ``folder``."""
    text = scenario.read_text()
    text, n_stop = re.subn(r"(?m)^stop_time = .*$", f"stop_time = {stop!r}", text)
    text, n_system = re.subn(r'(?m)^system = "(.*)"$', lambda m: f'system = "{(scenario.parent / m.group(1)).as_posix()}"', text)  # fmt: skip
    if n_stop != 1 or n_system != 1:
        raise RuntimeError(f"{scenario}: expected one stop_time and one system line")
    path = folder / f"{scenario.stem}-{stop:g}s.toml"
    path.write_text(text)
    return path


def peak(command: str, scenario: Path, out: Path) -> dict:
    """``pneucosim <command>`` in a fresh process: its peak RSS [MiB] and wall time [s]."""
    args = [
        str(ROOT / ".venv" / "bin" / "pneucosim"),
        command,
        str(scenario),
        "--out",
        str(out),
        "--overwrite",
    ]
    if command == "run":
        args.append("--quiet")
    t = time.perf_counter()
    proc = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t
    err = proc.stderr.read().decode(errors="replace")
    proc.stderr.close()
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(args)} exited {proc.returncode}: {err[-2000:]}")
    return {
        "peak_rss_mib": usage.ru_maxrss / 1024.0,  # KiB on Linux
        "wall_s": wall,
        "results_csv_mib": (out / "results.csv").stat().st_size / 2**20,
    }


def commands(a) -> int:
    stops = [float(s) for s in a.stops.split(",")]
    rows: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for command in a.commands.split(","):
            rows[command] = {}
            for stop in stops:
                sc = scenario_copy(tmp, stop, ROOT / a.scenario)
                runs = [peak(command, sc, tmp / f"{command}-{stop:g}") for _ in range(a.repeats)]
                row = {"runs": runs, "peak_rss_mib": max(r["peak_rss_mib"] for r in runs)}
                row["results_csv_mib"] = runs[-1]["results_csv_mib"]
                rows[command][f"{stop:g}"] = row
                print(
                    f"pneucosim {command:<9} {stop:6g} s: peak RSS {row['peak_rss_mib']:6.1f} MiB "
                    f"(results.csv {row['results_csv_mib']:5.1f} MiB, wall {runs[-1]['wall_s']:5.1f} s)",
                    flush=True,
                )
    ratios, ok = {}, True
    for command, by_stop in rows.items():
        short, long = by_stop[f"{stops[0]:g}"], by_stop[f"{stops[-1]:g}"]
        ratios[command] = long["peak_rss_mib"] / short["peak_rss_mib"]
        ok &= ratios[command] <= LIMIT
        print(
            f"pneucosim {command:<9} {stops[-1]:g} s / {stops[0]:g} s: {ratios[command]:.3f}x "
            f"(at most {LIMIT:g}x: {'yes' if ratios[command] <= LIMIT else 'NO'})"
        )
    path = write(
        "bench_long_run",
        {
            "machine": machine(),
            "scenario": a.scenario,
            "stop_times": stops,
            "repeats": a.repeats,
            "rows": rows,
            "peak_ratio": ratios,
            "limit": LIMIT,
            "flat": ok,
        },
    )
    print(f"wrote {path}")
    return 0 if ok else 1


def rss_mib() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def stepping(a) -> int:
    """The ISO 8608 class B road at 60 km/h for ``a.stop`` s, recording at 10 ms, in this process, its
    resident memory sampled while it steps: memory does not grow with simulated time while results stream."""
    from pneucosim.orchestrator.studies import cosim

    sc = cosim.load(ROOT / "scenarios" / "iso8608-b-60kmh.toml").with_changes(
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
        "bench_long_run_stepping",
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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stops", default="30,300", help="stop times [s], the shortest first (default 30,300)")
    ap.add_argument("--commands", default="run,reference", help="run, reference or both (default)")
    ap.add_argument(
        "--scenario", default=SCENARIO.relative_to(ROOT).as_posix(), help="relative to the checkout"
    )
    ap.add_argument(
        "--repeats", type=int, default=1, help="fresh processes per figure (the peak is their max)"
    )
    ap.add_argument("--stepping", action="store_true", help="instead: RSS sampled while one long run steps")
    ap.add_argument("--stop", type=float, default=1000.0, help="--stepping's stop time [s] (default 1000)")
    a = ap.parse_args(argv)
    return stepping(a) if a.stepping else commands(a)


if __name__ == "__main__":
    sys.exit(main())
