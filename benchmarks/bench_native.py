"""The paper loop on native C FMUs against pythonfmu FMUs, in one run: pneucosim's master on each kind (10 s at
1 ms, zero-order hold), the FMI floor of each kind (FMUs with the same interfaces that compute nothing), and
libcosim on the native FMUs. Medians of the loop's wall time over repeated runs, per macro step; ratios are of
medians measured in this one run.

    .venv/bin/python benchmarks/bench_native.py [--repeats 5] [--stop 10]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from pneucosim.fmus.wrappers import layout, native_build  # noqa: E402
from pneucosim.orchestrator.engine.ssd_write import write_ssd  # noqa: E402
from pneucosim.orchestrator.studies import cosim  # noqa: E402

from benchmarks import null_fmus  # noqa: E402
from benchmarks.common import machine, write  # noqa: E402
from tests import peers  # noqa: E402


def _swap(sc, system, fmus: dict, folder: Path, name: str, *, parameters: bool = True):
    """``sc`` on another set of FMUs of the same models (``fmus``: model -> path), through a new SSD."""
    _, mds, params = cosim.load_system(sc)
    swapped = system.__class__(
        folder / f"{name}.ssd",
        system.name,
        tuple(
            c.__class__(
                c.name,
                fmus[mds[c.name].modelName],
                c.source_text,
                c.parameters if parameters else {},
                c.connectors,
            )  # fmt: skip
            for c in system.components
        ),
        system.connections,
    )
    (folder / f"{name}.ssd").write_bytes(
        write_ssd(
            swapped,
            sources={c.name: str(fmus[mds[c.name].modelName]) for c in system.components},
            parameters=params if parameters else {},
            start=0.0,
            stop=sc.stop_time,
            step=sc.step,
        )
    )
    return sc.with_changes(system=folder / f"{name}.ssd", parameters=sc.parameters if parameters else {})


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--stop", type=float, default=10.0)
    args = ap.parse_args(argv)
    sc = (
        cosim.load(ROOT / "scenarios" / "paper-sine.toml")
        .with_changes(stop_time=args.stop, step=1e-3)  # per 1 ms macro step, as recorded
        .with_changes(extrapolation="zoh")
    )
    n = sc.n_steps
    system, mds, _ = cosim.load_system(sc)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        native = native_build.ensure_built()
        null_native = {
            m: native_build.build_one(m, tmp / "null-native", win64=False, null=True)[0]
            for m in layout.MODELS
        }
        null_python = null_fmus.build(tmp / "null-python")
        runs = {
            "pythonfmu loop": sc,
            "native loop": _swap(sc, system, native, tmp, "native"),
            "pythonfmu FMI floor": _swap(sc, system, null_python, tmp, "null-python", parameters=False),
            "native FMI floor": _swap(sc, system, null_native, tmp, "null-native", parameters=False),
        }
        times = {k: [] for k in [*runs, "libcosim, native FMUs"]}
        nat_system, _, nat_params = cosim.load_system(runs["native loop"])
        for _ in range(args.repeats):  # interleaved, so that a slow spell of the machine hits every row alike
            for name, run in runs.items():
                r = cosim.simulate(run, build=name.endswith("loop"))
                assert r.metadata["run"]["complete"], (name, r.metadata["run"])
                times[name].append(r.metadata["run"]["loop_wall_time"])
            t = time.perf_counter()
            peers.run_libcosim(runs["native loop"], nat_system, nat_params, record=["plant.z_s"])
            times["libcosim, native FMUs"].append(time.perf_counter() - t)
    per_step = {k: statistics.median(v) / n * 1e6 for k, v in times.items()}
    ratios = {
        "pythonfmu loop / native loop": per_step["pythonfmu loop"] / per_step["native loop"],
        "native loop / native FMI floor": per_step["native loop"] / per_step["native FMI floor"],
        "pythonfmu FMI floor / native FMI floor": per_step["pythonfmu FMI floor"]
        / per_step["native FMI floor"],
        "libcosim / master, native FMUs": per_step["libcosim, native FMUs"] / per_step["native loop"],
    }
    print(
        f"paper loop, {args.stop:g} s at {sc.step * 1e3:g} ms (zero-order hold), medians of {args.repeats}:"
    )
    for k, v in per_step.items():
        print(f"  {k:28s} {v:8.1f} us/step   {1e6 * sc.step / v:6.1f}x real time")
    for k, v in ratios.items():
        print(f"  {k:40s} {v:6.2f}")
    path = write(
        "bench_native",
        {
            "machine": machine(),
            "stop_time": args.stop,
            "step": sc.step,
            "repeats": args.repeats,
            "us_per_step": per_step,
            "real_time_factor": {k: 1e6 * sc.step / v for k, v in per_step.items()},
            "ratios": ratios,
            "loop_seconds": times,
        },
    )
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
