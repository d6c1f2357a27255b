"""Shared helpers of the benchmarks: repeated timing with medians, machine facts, JSON output."""

from __future__ import annotations

import json
import os
import platform
import statistics
import time
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"


def machine() -> dict:
    from pneucosim.orchestrator.studies.cosim import versions

    info = versions()
    info.update(
        {
            "cpus": os.cpu_count(),
            "processor": platform.processor() or platform.machine(),
            "date": time.strftime("%Y-%m-%d %H:%M:%S"),
        }
    )
    return info


def median_time(fn, repeats: int) -> tuple[float, list[float], object]:
    """Median wall time of ``fn()`` over ``repeats`` calls, every time, and the last result."""
    times, out = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), times, out


def write(name: str, data: dict) -> Path:
    RESULTS.mkdir(exist_ok=True)
    path = RESULTS / f"{name}.json"
    path.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
    return path


def on_warm_cluster(workers: int, run, repeats: int) -> tuple[float, list[float]]:
    """Start a local Dask cluster of ``workers`` processes, call ``run(address, "warm")`` once (imports, FMU
    caches), then time ``run(address, i)`` ``repeats`` times; ``(start-up seconds, the timings)``."""
    from dask.distributed import LocalCluster

    t0 = time.perf_counter()
    cluster = LocalCluster(
        n_workers=workers, threads_per_worker=1, processes=True, dashboard_address="127.0.0.1:0"
    )
    startup = time.perf_counter() - t0
    try:
        run(cluster.scheduler_address, "warm")
        times = []
        for i in range(repeats):
            t = time.perf_counter()
            run(cluster.scheduler_address, i)
            times.append(time.perf_counter() - t)
    finally:
        cluster.close()
    return startup, times
