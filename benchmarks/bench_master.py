"""Cost per macro step of the paper closed loop (4 FMUs, h = 1 ms, 10 s, zero-order hold) for pneucosim's
master, the same pure models in-process without FMI, libcosim on the same FMUs, an fmpy container FMU of the
same FMUs, and the bare FMI call floor (the same interfaces on FMUs that do nothing). Medians over repeated runs; ratios are
measured in this one run. One more row: the master with the shipped linear extrapolation.

    .venv/bin/python benchmarks/bench_master.py [--repeats 3] [--stop 10]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from pneucosim.orchestrator.engine.ssd_write import write_ssd  # noqa: E402
from pneucosim.orchestrator.studies import cosim, inprocess  # noqa: E402

from benchmarks import null_fmus  # noqa: E402
from benchmarks.common import machine, median_time, write  # noqa: E402
from tests import peers  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--stop", type=float, default=10.0)
    args = ap.parse_args(argv)
    # at 1 ms, the step its recorded figures were measured at (paper-sine.toml ships 0.125 ms since its
    # command is held)
    shipped = cosim.load(ROOT / "scenarios" / "paper-sine.toml").with_changes(stop_time=args.stop, step=1e-3)
    # the per-step comparison is of plain Jacobi with zero-order hold (what the in-process yardstick, libcosim
    # and the container do); the shipped linear extrapolation is one more row
    sc = shipped.with_changes(extrapolation="zoh")
    n = sc.n_steps
    system, mds, params = cosim.load_system(sc)
    rows = {}
    loop_times = []

    null_loop_times = []

    def master_run():
        r = cosim.simulate(sc)
        loop_times.append(r.metadata["run"]["loop_wall_time"])

    def null_run():
        r = cosim.simulate(null_sc, build=False)
        null_loop_times.append(r.metadata["run"]["loop_wall_time"])

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        record = list(sc.record)
        container = peers.fmpy_container(system, mds, record, sc.step, tmp / "container.fmu")
        from fmpy import simulate_fmu

        nulls = null_fmus.build(tmp / "null")
        null_system = system.__class__(
            tmp / "null.ssd",
            system.name,
            tuple(
                c.__class__(c.name, nulls[mds[c.name].modelName], c.source_text, {}, c.connectors)
                for c in system.components
            ),
            system.connections,
        )
        (tmp / "null.ssd").write_bytes(
            write_ssd(
                null_system,
                sources={c.name: f"null/{nulls[mds[c.name].modelName].name}" for c in system.components},
                parameters={},
                start=0.0,
                stop=sc.stop_time,
                step=sc.step,
            )
        )
        null_sc = sc.with_changes(system=tmp / "null.ssd", parameters={})
        contenders = [
            ("pneucosim master (whole run)", master_run, "load, instantiate, init, step, record"),
            (
                "pneucosim master, linear extrapolation (whole run)",
                lambda: cosim.simulate(shipped),
                "as scenarios/paper-sine.toml ships (the command held), at 1 ms",
            ),
            (
                "pure models in-process, no FMI",
                lambda: inprocess.run(sc),
                "same arithmetic, bit-identical result",
            ),
            (
                "libcosim (same FMUs)",
                lambda: peers.run_libcosim(sc, system, params),
                "fixed-step, observer on",
            ),
            (
                "fmpy container_fmu (same FMUs)",
                lambda: simulate_fmu(
                    str(container),
                    stop_time=sc.stop_time,
                    step_size=sc.step,
                    output_interval=sc.step,
                    output=record,
                ),
                "",
            ),
            (
                "FMI floor (FMUs doing nothing)",
                null_run,
                "doStep + get/set through pythonfmu and ctypes, recorder on",
            ),
        ]
        times = {label: [] for label, _, _ in contenders}
        print(f"paper loop, h = {sc.step} s, {sc.stop_time} s = {n} steps; {args.repeats} interleaved rounds")
        for _ in range(args.repeats):  # interleaved, so that the machine's drift hits every contender alike
            for label, fn, _ in contenders:
                med, _, _ = median_time(fn, 1)
                times[label].append(med)
        for label, _, note in contenders:
            med = statistics.median(times[label])
            rows[label] = {
                "median_s": med,
                "runs_s": times[label],
                "per_step_us": 1e6 * med / n,
                "note": note,
            }
        for label, runs, note in (
            ("pneucosim master (stepping loop)", loop_times, "the loop alone"),
            ("FMI floor (stepping loop)", null_loop_times, "the null FMUs' loop alone"),
        ):
            med = statistics.median(runs)
            rows[label] = {"median_s": med, "runs_s": runs, "per_step_us": 1e6 * med / n, "note": note}
    for label, r in rows.items():
        print(f"  {label:<50} {r['per_step_us']:9.1f} us/step   (median {r['median_s']:.2f} s)")
    base = rows["pneucosim master (stepping loop)"]["per_step_us"]
    print("\nratios to pneucosim's stepping loop:")
    for label, r in rows.items():
        r["ratio_to_master_loop"] = r["per_step_us"] / base
        print(f"  {label:<50} {r['ratio_to_master_loop']:6.2f}x")
    rtf = sc.stop_time / rows["pneucosim master (whole run)"]["median_s"]
    print(f"\nreal-time factor of the whole run: {rtf:.2f}x")
    summary = per_step_summary(rows, sc.step)
    print("\nper macro step:")
    for key, value in summary.items():
        print(f"  {key:<40} {value:8.2f}")
    path = write(
        "bench_master",
        {
            "machine": machine(),
            "steps": n,
            "step": sc.step,
            "rows": rows,
            "real_time_factor": rtf,
            "per_step": summary,
        },
    )
    print(f"wrote {path}")
    return 0


def per_step_summary(rows: dict, step: float) -> dict:
    """What a macro step costs, split: the models' own work (the same models stepped in-process, no FMI),
    the FMI floor (the same master and interfaces on FMUs that do nothing), and what the master adds on
    top of both; with libcosim on the same FMUs for comparison."""
    loop = rows["pneucosim master (stepping loop)"]["per_step_us"]
    model = rows["pure models in-process, no FMI"]["per_step_us"]
    floor = rows["FMI floor (stepping loop)"]["per_step_us"]
    return {
        "master loop [us]": loop,
        "model work [us]": model,
        "FMI floor [us]": floor,
        "master overhead [us]": loop - model - floor,
        "loop / (model work + FMI floor)": loop / (model + floor),
        "loop / in-process": loop / model,
        "model work / FMI floor": model / floor,
        "libcosim [us]": rows["libcosim (same FMUs)"]["per_step_us"],
        "libcosim / pneucosim loop": rows["libcosim (same FMUs)"]["per_step_us"] / loop,
        "stepping loop real-time factor": 1e6 * step / loop,
    }


if __name__ == "__main__":
    sys.exit(main())
