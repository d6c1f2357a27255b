"""The ``pneucosim`` sub-commands that run one scenario or study in this process: build, run, reference,
regress, compare, check, export-ssp. Each is a thin layer over a library function; ``cli.py`` parses the
command line and maps exceptions to exit statuses."""

from __future__ import annotations

import math
import sys
from pathlib import Path

from .engine.errors import EXIT_FAILED, ScenarioError
from .engine.runfolder import STOP, RunFolder, check_writable


def cmd_build(args) -> int:
    from ..fmus import builder, native_build

    if args.native:
        out = Path(args.out).resolve() if args.out else native_build.DEFAULT_OUT
        check_writable(out, "--out", folder=True)
        try:
            built = native_build.build(out, win64=True if args.strict else None)
        except native_build.NativeBuildError as exc:
            print(f"pneucosim build: {exc}", file=sys.stderr)
            return 1
        for path, platforms in built:
            print(f"wrote {path} (binaries: {', '.join(platforms) or 'none'}; sources/)")
        if any("win64" not in platforms for _, platforms in built):
            print(
                f"warning: no win64 binaries: {native_build.MINGW} is not on PATH (Debian: apt-get install "
                "gcc-mingw-w64-x86-64); the FMUs' sources/ still build on Windows",
                file=sys.stderr,
            )
        return 0
    out = Path(args.out).resolve() if args.out else builder.DEFAULT_OUT  # the build runs from the checkout
    check_writable(out, "--out", folder=True)
    if args.strict:
        from ..fmus import native

        try:
            native.locate()
        except native.KernelError as exc:
            print(f"pneucosim build: --strict: the compiled kernels cannot be built: {exc}", file=sys.stderr)
            return 1
    for path in builder.build(out):
        print(f"wrote {path}")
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
    import time

    return Path("runs") / f"{name}-{time.strftime('%Y%m%d-%H%M%S')}"


def cmd_run(args) -> int:
    from .engine import scenario
    from .studies import cosim, report

    sc = scenario.load(args.scenario)
    cosim.load_system(sc)  # every problem of the system and its FMUs before the folder is touched
    out = Path(args.out) if args.out else default_out(sc.name)
    with RunFolder(out, "run", overwrite=args.overwrite):
        result = cosim.simulate(sc, out_dir=out, stop=STOP, progress=Progress(sc.name, not args.quiet))
        m = _write_metrics(result, out)
        rep = report.run_report(result, m, out)
    if not args.quiet:
        print(f"wrote {out / 'results.csv'}, {out / 'metrics.json'}, {out / 'metadata.json'}, {rep}")
    if not result.complete:
        print(f"pneucosim: run incomplete: {result.error}", file=sys.stderr)
        print(f"pneucosim: results up to the failure are in {out}", file=sys.stderr)
    if STOP.requested:
        return STOP.exit_code()
    return 0 if result.complete else EXIT_FAILED


def _write_metrics(result, out: Path) -> dict:
    import json

    from .studies import metrics

    m = metrics.compute(result.signals)
    m["complete"] = result.complete
    m["events"] = result.metadata.get("events", [])
    (out / "metrics.json").write_text(json.dumps(m, indent=2, sort_keys=True) + "\n")
    return m


def cmd_reference(args) -> int:
    from .engine import scenario
    from .studies import cosim, reference, report

    sc = scenario.load(args.scenario)
    cosim.load_system(sc)
    out = Path(args.out) if args.out else default_out(f"{sc.name}-reference")
    if not (0 < args.rtol < 1):
        raise ScenarioError("--rtol", [f"{args.rtol!r}: must be a relative tolerance in (0, 1)"])
    if args.baseline:
        check_writable(Path(args.baseline), "--baseline", folder=True)
    tol = reference.Tolerances(method=args.method, rtol=args.rtol, integrator=args.integrator)
    with RunFolder(out, "reference", overwrite=args.overwrite):
        result = reference.simulate(sc, tolerances=tol, out_dir=out)
        m = _write_metrics(result, out)
        report.run_report(result, m, out)
    if args.baseline:
        from .studies import baseline

        for path in baseline.write(result, m, Path(args.baseline)):
            print(f"wrote baseline {path}")
    print(
        f"wrote {out / 'results.csv'}, {out / 'metrics.json'} ({tol.method} by "
        f"{result.metadata['reference']['integrator']}, rtol {tol.rtol:g}, "
        f"{result.metadata['reference']['rhs_calls']} rhs calls, {result.metadata['reference']['wall_time']:.1f} s)"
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


def _parse_steps(text):
    try:
        steps = [float(s) for s in text.split(",") if s.strip()]
    except ValueError:
        steps = []
    if len(steps) < 2 or any(not (0 < s < math.inf) for s in steps):
        raise ScenarioError(
            "--steps", [f"{text!r}: expected at least two positive, finite step sizes, e.g. 4e-3,2e-3,1e-3"]
        )
    return steps


def cmd_regress(args) -> int:
    from .engine import scenario
    from .studies import cosim, regress

    sc = scenario.load(args.scenario)
    steps = _parse_steps(args.steps) if args.steps else list(sc.regress_steps)
    horizon = args.horizon if args.horizon is not None else (sc.regress_horizon or sc.stop_time)
    largest = max(steps)
    problems = [
        f"step {h:g} does not divide the largest step {largest:g}"
        for h in steps
        if abs(largest / h - round(largest / h)) > 1e-9
    ]
    if not (0 < horizon < float("inf")):
        raise ScenarioError("--horizon", [f"{horizon!r}: must be a positive number of seconds"])
    if abs(horizon / largest - round(horizon / largest)) > 1e-9:
        problems.append(f"horizon {horizon:g} s is not a whole number of the largest step {largest:g} s")
    if problems:
        raise ScenarioError(args.scenario, problems)
    sc = sc.with_changes(stop_time=sc.start_time + horizon)
    cosim.load_system(sc)
    out = Path(args.out) if args.out else default_out(f"{sc.name}-regress")
    thresholds = {**sc.thresholds, **_parse_thresholds(args.threshold)}
    progress = (lambda h: print(f"  h = {h:g} s done", file=sys.stderr)) if not args.quiet else None
    with RunFolder(out, "regress", overwrite=args.overwrite):
        result = regress.regress(sc, steps, progress=progress)
        files = regress.write(result, out)
        print(regress.table(result))
        if args.methods:
            import json

            comparison = regress.methods(sc, steps)
            (out / "methods.json").write_text(json.dumps(comparison, indent=2) + "\n")
            with open(out / "regress.md", "a") as f:
                f.write(
                    "\n## Coupling methods: error vs wall time\n\n" + regress.methods_table(comparison) + "\n"
                )
            print()
            print(regress.methods_table(comparison))
            files.append(out / "methods.json")
    print("wrote " + ", ".join(str(f) for f in files))
    bad = regress.violations(result, thresholds)
    for line in bad:
        print(f"pneucosim: regression threshold exceeded: {line}", file=sys.stderr)
    return EXIT_FAILED if bad else 0


def cmd_compare(args) -> int:
    from .engine import scenario
    from .studies import compare, cosim

    sc = scenario.load(args.scenario)
    variants = args.variants.split(",") if args.variants else list(compare.VARIANTS)
    from .. import controller

    bad = [v for v in variants if v not in controller.VARIANTS]
    if bad:
        raise ScenarioError(
            "--variants", [f"{v!r}: unknown variant (allowed: {', '.join(controller.VARIANTS)})" for v in bad]
        )
    cosim.load_system(sc)
    out = Path(args.out) if args.out else default_out(f"{sc.name}-compare")
    if args.readme and not Path(args.readme).is_file():
        raise ScenarioError("--readme", [f"{args.readme!r}: no such file"])
    if args.tuned:
        scenario.load(args.tuned)  # a scenario file, checked before any work
    progress = (lambda v: print(f"  {v} done", file=sys.stderr)) if not args.quiet else None
    with RunFolder(out, "compare", overwrite=args.overwrite):
        result = compare.compare(
            sc,
            variants,
            out_dir=out / "runs",
            with_reference=not args.no_reference,
            progress=progress,
            tuned=args.tuned,
        )
        files = compare.write(result, out)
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
    print("wrote " + ", ".join(str(f) for f in files[:2]) + f" and {len(files) - 2} figures")
    if args.readme:
        changed = compare.update_readme(Path(args.readme), result)
        print(f"{'updated' if changed else 'unchanged'}: {args.readme}")
    return 0


def cmd_check(args) -> int:
    from .engine import scenario
    from .studies import cosim

    if scenario.is_sweep_file(args.scenario):
        from .studies import sweep as sw

        sweep = sw.load(args.scenario)
        sw.check_axes(sweep)
        print(f"{args.scenario}: ok (sweep of {len(sweep.cases())} cases over {len(sweep.axes)} axes)")
        return 0
    sc = scenario.load(args.scenario)
    system, mds, params = cosim.load_system(sc)
    print(
        f"{args.scenario}: ok ({len(system.components)} components, {len(system.connections)} connections, "
        f"{sc.n_steps} steps of {sc.step:g} s, {sc.algorithm})"
    )
    return 0


def cmd_export_ssp(args) -> int:
    from .engine import scenario
    from .studies import ssp_export

    out = Path(args.out)
    check_writable(out, "--out", folder=False)
    if out.suffix != ".ssp":
        raise ScenarioError("--out", [f"{args.out!r}: must name an .ssp file"])
    sc = scenario.load(args.scenario)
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
    from .engine import scenario
    from .studies import fmu_export

    out = Path(args.out).resolve()
    check_writable(out, "--out", folder=False)
    if out.suffix != ".fmu":
        raise ScenarioError("--out", [f"{args.out!r}: must name an .fmu file"])
    sc = scenario.load(args.scenario)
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
