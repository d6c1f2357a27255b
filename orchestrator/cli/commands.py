"""The ``pneucosim`` sub-commands that run one scenario or study in this process: build, run, reference,
regress, compare, check, export-ssp. Each is a thin layer over a library function; ``main.py`` parses the
command line and maps exceptions to exit statuses."""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

from ... import building
from ..engine.errors import EXIT_FAILED, ScenarioError
from ..engine.runfolder import check_writable
from ..engine.stop_signals import STOP


def _checked(path):
    """The scenario file at ``path``, every problem of the file and against its FMUs listed at once (exit 2
    before any work): the first thing each command that runs a scenario does."""
    from ..studies import cosim  # lazy: each command loads only the studies it runs

    return cosim.check_scenario(path)[0]


def cmd_build(args) -> int:
    try:
        paths = building.build(args.out, native=args.native, strict=args.strict)
    except building.BuildError as exc:
        print(f"pneucosim build: {exc}", file=sys.stderr)
        return 1
    for path in paths:
        platforms = paths.platforms.get(path)
        print(
            f"wrote {path}"
            + (f" (binaries: {', '.join(platforms) or 'none'}; sources/)" if args.native else "")
        )
    for warning in paths.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    return 0


class Progress:
    """A one-line progress bar on stderr, shown only on a terminal."""

    def __init__(self, label: str, enabled: bool):
        self.label, self.enabled = label, enabled and sys.stderr.isatty()

    def __call__(self, n: int, total: int):
        if self.enabled:
            frac = n / total
            bar = "#" * int(30 * frac)
            sys.stderr.write(f"\r{self.label} [{bar:<30}] {100 * frac:5.1f}%")
            if n >= total:
                sys.stderr.write("\n")
            sys.stderr.flush()


def default_out(name: str) -> Path:
    return Path("runs") / f"{name}-{time.strftime('%Y%m%d-%H%M%S')}"


def cmd_run(args) -> int:
    from ... import workflows  # lazy: each command loads only the studies it runs

    sc = _checked(args.scenario)
    if args.strict:
        sc = workflows.load(sc, limits={"strict": True})
    out = Path(args.out) if args.out else default_out(sc.name)
    result = workflows.run(sc, out=out, overwrite=args.overwrite, progress=Progress(sc.name, not args.quiet))
    if not args.quiet:
        print(
            f"wrote {out / 'results.csv'}, {out / 'metrics.json'}, {out / 'metadata.json'}, {out / 'report.md'}"
        )
        print(f"kernels: {kernels_line(result.metadata)}")
    if not result.complete and result.metadata.get("run", {}).get("failed_on"):
        print(f"pneucosim: run failed: {result.error}", file=sys.stderr)
        print(f"pneucosim: the whole run's results are in {out}", file=sys.stderr)
    elif not result.complete:
        print(f"pneucosim: run incomplete: {result.error}", file=sys.stderr)
        print(f"pneucosim: results up to the failure are in {out}", file=sys.stderr)
    if STOP.requested:
        return STOP.exit_code()
    return 0 if result.complete else EXIT_FAILED


def kernels_line(metadata: dict) -> str:
    """Which path each FMU computed with, grouped: ``native (lib...) in controller, plant, road``."""
    by_path: dict[str, list[str]] = {}
    for name, path in sorted(metadata.get("kernels", {}).items()):
        by_path.setdefault(path, []).append(name)
    return "; ".join(f"{path} in {', '.join(names)}" for path, names in by_path.items()) or "none reported"


def cmd_reference(args) -> int:
    from ... import workflows  # lazy: each command loads only the studies it runs

    sc = _checked(args.scenario)
    out = Path(args.out) if args.out else default_out(f"{sc.name}-reference")
    if not (0 < args.rtol < 1):  # (method and integrator are argparse choices)
        raise ScenarioError("--rtol", [f"{args.rtol!r}: must be a relative tolerance in (0, 1)"])
    if args.baseline:
        check_writable(Path(args.baseline), "--baseline", folder=True)
    result = workflows.reference(
        sc, out=out, overwrite=args.overwrite, method=args.method, rtol=args.rtol, integrator=args.integrator
    )
    if args.baseline:
        from ..studies import regression_baseline  # lazy: only --baseline needs it

        changed = regression_baseline.write(result, result.metrics, Path(args.baseline))
        for path in changed:
            print(f"wrote baseline {path}")
        if not changed:
            print(f"baseline unchanged: {args.baseline}")
    ref = result.metadata["reference"]
    print(
        f"wrote {out / 'results.csv'}, {out / 'metrics.json'} ({ref['method']} by {ref['integrator']}, rtol "
        f"{ref['rtol']:g}, {ref['rhs_calls']} rhs calls, {ref['wall_time']:.1f} s)"
    )
    if not result.complete:
        print(f"pneucosim: reference incomplete: {result.error}", file=sys.stderr)
        return EXIT_FAILED
    return 0


def _parse_thresholds(items) -> dict:
    out = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        try:
            out[name] = float(value)
        except ValueError:
            sep = ""
        if not sep or "." not in name:
            raise ScenarioError("--threshold", [f"{item!r}: expected component.variable=max_error"])
    return out


def cmd_regress(args) -> int:
    from ... import comparisons  # lazy: each command loads only the studies it runs
    from ..studies import regress  # lazy: as above

    sc = _checked(args.scenario)
    steps = comparisons.check_steps(args.steps.split(","), "--steps") if args.steps else None
    if args.horizon is not None and not (0 < args.horizon < math.inf):
        raise ScenarioError("--horizon", [f"{args.horizon!r}: must be a positive number of seconds"])
    thresholds = {**regress.settings(sc).thresholds, **_parse_thresholds(args.threshold)}
    out = Path(args.out) if args.out else default_out(f"{sc.name}-regress")
    progress = (lambda h: print(f"  h = {h:g} s done", file=sys.stderr)) if not args.quiet else None
    table = comparisons.regress(
        sc, steps, args.horizon, methods=args.methods, out=out, overwrite=args.overwrite, progress=progress
    )
    print(regress.table(table.data))
    files = [out / "regress.json", out / "regress.md", out / "regress.png"]
    if args.methods:
        print()
        print(regress.methods_table(table.data["methods"]))
        files.append(out / "methods.json")
    print("wrote " + ", ".join(str(f) for f in files if f.exists()))
    bad = regress.violations(table.data, thresholds)
    for line in bad:
        print(f"pneucosim: regression threshold exceeded: {line}", file=sys.stderr)
    return EXIT_FAILED if bad else 0


def cmd_compare(args) -> int:
    from ... import comparisons  # lazy: each command loads only the studies it runs
    from ..studies import compare  # lazy: as above

    sc = _checked(args.scenario)
    variants = args.variants.split(",") if args.variants else None
    out = Path(args.out) if args.out else default_out(f"{sc.name}-compare")
    if args.readme and not Path(args.readme).is_file():
        raise ScenarioError("--readme", [f"{args.readme!r}: no such file"])
    progress = (lambda v: print(f"  {v} done", file=sys.stderr)) if not args.quiet else None
    try:
        table = comparisons.compare(sc, variants, tuned=args.tuned, reference=not args.no_reference, out=out,
                                  overwrite=args.overwrite, progress=progress)  # fmt: skip
    except ScenarioError as exc:
        if exc.path == "variants":
            raise ScenarioError("--variants", exc.problems) from None
        raise
    result = table.data
    print(compare.markdown_block(result))
    for v in compare.flagged(result):
        d = compare.agreement(result)[v]
        print(
            f"pneucosim: warning: {v}: co-simulation {d:+.1f} % from the monolithic reference (over "
            f"{compare.AGREEMENT_LIMIT:g} %): the coupling shapes this result (see docs/coupling.md)",
            file=sys.stderr,
        )
    for v, m in result["variants"].items():
        if not m["complete"]:  # a variant whose loop breaks down is a result of the comparison, said loudly
            first = (m.get("error") or "").splitlines()[0] if m.get("error") else "incomplete"
            print(f"pneucosim: warning: {v}: its co-simulation stopped ({first}); its row covers the run up to "
                  "there and is marked (incomplete)", file=sys.stderr)  # fmt: skip
    figures = sorted(out.glob("compare_*.png"))
    print(f"wrote {out / 'comparison.md'}, {out / 'comparison.json'} and {len(figures)} figures")
    if args.readme:
        changed = compare.update_readme(Path(args.readme), result)
        print(f"{'updated' if changed else 'unchanged'}: {args.readme}")
    return 0


def cmd_check(args) -> int:
    from ..studies import cosim, sweep_file, tune  # lazy: each command loads only the studies it runs

    if tune.is_tuning_file(args.scenario):  # [[param]] tables: a tuning file, checked as `tune` checks it
        t = tune.load(args.scenario)
        print(
            f"{args.scenario}: ok (tuning of {', '.join(p.name for p in t.params)} on {t.base.name}"
            + (
                f" and {len(t.cases)} road case{'' if len(t.cases) == 1 else 's'} ({len(t.held_out)} held out)"
                if t.cases or t.held_out
                else ""
            )
            + f", about {t.budget} evaluations)"
        )
        return 0
    if sweep_file.is_sweep_file(args.scenario):
        from ..studies import sweep as sw  # lazy: only a sweep file needs it

        sweep = sw.load(args.scenario)
        sw.check_axes(sweep)
        print(f"{args.scenario}: ok (sweep of {len(sweep.cases())} cases over {len(sweep.axes)} axes)")
        return 0
    sc, system, mds, params = cosim.check_scenario(args.scenario)
    print(
        f"{args.scenario}: ok ({len(system.components)} components, {len(system.connections)} connections, "
        f"{sc.n_steps} steps of {sc.step:g} s, {sc.algorithm})"
    )
    return 0


def cmd_export_ssp(args) -> int:
    from ..studies import cosim, ssp_export  # lazy: each command loads only the studies it runs

    out = Path(args.out)
    check_writable(out, "--out", folder=False)
    if out.suffix != ".ssp":
        raise ScenarioError("--out", [f"{args.out!r}: must name an .ssp file"])
    sc = cosim.load(args.scenario)
    path, strings = ssp_export.export(sc, out)
    print(f"wrote {path}")
    kept = ssp_export.not_carried(sc)
    if kept:
        print(
            f"note: {', '.join(kept)} stays pneucosim's (an SSP carries no master settings): other tools "
            f"run this archive as Jacobi with zero-order hold at h = {sc.step:g} s",
            file=sys.stderr,
        )
    if strings:
        print(
            f"note: {', '.join(strings)} bound as ssv:String, which OMSimulator 3.0 does not apply "
            "(fmpy and libcosim do)",
            file=sys.stderr,
        )
    return 0


def cmd_export_fmu(args) -> int:
    from ..studies import cosim, fmu_export  # lazy: each command loads only the studies it runs

    out = Path(args.out).resolve()
    check_writable(out, "--out", folder=False)
    if out.suffix != ".fmu":
        raise ScenarioError("--out", [f"{args.out!r}: must name an .fmu file"])
    sc = cosim.load(args.scenario)
    try:
        path, python = fmu_export.export(sc, out)
    except fmu_export.ExportError as exc:
        print(f"pneucosim export-fmu: {exc}", file=sys.stderr)
        return 1
    print(f"wrote {path}")
    notes = []
    if sc.extrapolation != "zoh" or sc.extrapolate:
        notes.append(
            f"master.extrapolation = {sc.extrapolation!r} stays pneucosim's: the container holds its inputs"
        )
    if sc.time_grid != "products":
        notes.append('the container passes t0 + n*h (pneucosim\'s [master] time = "products")')
    if python:
        notes.append(f"{', '.join(python)} embedded as pythonfmu FMUs: the host needs a Python for them")
    for note in notes:
        print(f"note: {note}", file=sys.stderr)
    return 0
