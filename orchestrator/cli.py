"""``pneucosim`` command line. Each sub-command is a thin layer over a library function.

Exit status: 0 success, 1 the simulation failed (results so far are written and marked incomplete),
2 bad input (scenario, file or option), 130 interrupted.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from ..fmus import native
from ..fmus.validation import ParameterError
from .errors import CosimError, FmuRefused, ScenarioError
from .runfolder import STOP, Interrupted, RunFolder, check_writable, checkpoint

EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 1, 2, 130


def _cmd_build(args) -> int:
    from ..fmus import builder

    out = Path(args.out) if args.out else builder.DEFAULT_OUT
    check_writable(out, "--out", folder=True)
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


def _default_out(name: str) -> Path:
    import time

    return Path("runs") / f"{name}-{time.strftime('%Y%m%d-%H%M%S')}"


def _cmd_run(args) -> int:
    from . import cosim, report, scenario

    sc = scenario.load(args.scenario)
    cosim.load_system(sc)  # every problem of the system and its FMUs before the folder is touched
    out = Path(args.out) if args.out else _default_out(sc.name)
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

    from . import metrics

    m = metrics.compute(result.signals)
    m["complete"] = result.complete
    m["events"] = result.metadata.get("events", [])
    (out / "metrics.json").write_text(json.dumps(m, indent=2, sort_keys=True) + "\n")
    return m


def _cmd_reference(args) -> int:
    from . import cosim, reference, report, scenario

    sc = scenario.load(args.scenario)
    cosim.load_system(sc)
    out = Path(args.out) if args.out else _default_out(f"{sc.name}-reference")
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
        from . import baseline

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
    if len(steps) < 2 or any(not (s > 0) for s in steps):
        raise ScenarioError(
            "--steps", [f"{text!r}: expected at least two positive step sizes, e.g. 4e-3,2e-3,1e-3"]
        )
    return steps


def _cmd_regress(args) -> int:
    from . import cosim, regress, scenario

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
    out = Path(args.out) if args.out else _default_out(f"{sc.name}-regress")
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


def _cmd_compare(args) -> int:
    from . import compare, cosim, scenario

    sc = scenario.load(args.scenario)
    variants = args.variants.split(",") if args.variants else list(compare.VARIANTS)
    from .. import controller

    bad = [v for v in variants if v not in controller.VARIANTS]
    if bad:
        raise ScenarioError(
            "--variants", [f"{v!r}: unknown variant (allowed: {', '.join(controller.VARIANTS)})" for v in bad]
        )
    cosim.load_system(sc)
    out = Path(args.out) if args.out else _default_out(f"{sc.name}-compare")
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
    print("wrote " + ", ".join(str(f) for f in files[:2]) + f" and {len(files) - 2} figures")
    if args.readme:
        changed = compare.update_readme(Path(args.readme), result)
        print(f"{'updated' if changed else 'unchanged'}: {args.readme}")
    return 0 if all(m["complete"] for m in result["variants"].values()) else EXIT_FAILED


def _cmd_sweep(args) -> int:
    from . import sweep as sw

    sweep = sw.load(args.sweep)
    if args.workers is not None and args.workers < 1:
        raise ScenarioError("--workers", [f"{args.workers}: must be >= 1"])
    if args.scheduler is not None:
        _check_scheduler(args.scheduler)
    out = Path(args.out) if args.out else _default_out(f"{sweep.path.stem}")
    sw.check_axes(sweep)
    with RunFolder(out, "sweep", overwrite=args.overwrite, resume=True):
        context = sw.context(sweep)
        n_cases = len(sweep.cases())
        done = len(sw.resumable(sw.read_rows(out), sweep, context, retry_failed=args.retry_failed))
        if not args.quiet:
            where = args.scheduler or f"a local cluster of {args.workers or os.cpu_count()} worker processes"
            print(f"{n_cases} cases ({done} already in {out}), on {where}", file=sys.stderr)
        rows = sw.run(
            sweep,
            out,
            workers=args.workers,
            scheduler=args.scheduler,
            progress=Progress("sweep", not args.quiet),
            retry_failed=args.retry_failed,
        )
    failed = [r for r in rows if r["status"] != "ok"]
    print(f"wrote {out / 'sweep.csv'}: {len(rows)} cases, {len(failed)} not ok")
    for r in failed[:10]:
        print(f"  case {r['case']} {r['status']}: {r['error']}", file=sys.stderr)
    return 0


def _cmd_tune(args) -> int:
    from . import tune, tune_search

    if args.workers is not None and args.workers < 1:
        raise ScenarioError("--workers", [f"{args.workers}: must be >= 1"])
    if args.scheduler is not None:
        _check_scheduler(args.scheduler)
    from . import scenario

    if scenario.is_sweep_file(args.spec):  # names a base scenario: a tuning file
        if args.params:
            raise ScenarioError("--params", [f"{args.spec}: a tuning file names its parameters itself"])
        t = tune.load(args.spec)
        if args.budget is not None:
            t = tune.Tuning(**{**vars(t), "budget": args.budget})
    elif args.params:
        t = tune.from_command_line(args.spec, args.params, args.budget or 200, args.seed)
        if args.min_adaptation is not None:
            t = tune.Tuning(**{**vars(t), "min_adaptation": args.min_adaptation})
    else:
        raise ScenarioError("--params", ["a scenario needs --params NAME[,NAME...] (or give a tuning file)"])
    out = Path(args.out)
    with RunFolder(out, "tune", overwrite=args.overwrite, resume=True, log=tune_search.LOG):
        if not args.quiet:
            where = args.scheduler or f"a local cluster of {args.workers or os.cpu_count()} worker processes"
            print(
                f"tuning {', '.join(p.name for p in t.params)} of {t.base.name}: about {t.budget} evaluations "
                f"(co-simulation at h and h/{t.finer}{', reference' if t.reference else ''}), on {where}",
                file=sys.stderr,
            )
        summary = tune_search.run(t, out, workers=args.workers, scheduler=args.scheduler, quiet=args.quiet)
    best = ", ".join(f"{k} = {v:.6g}" for k, v in summary["best"].items())
    print(f"best: {best}; robust score {summary['score']:.4g}")
    for label, r in (summary["runs"] or {}).items():
        print(f"  {label}: RMS acc. {r['rms_acceleration']:.4f} m/s², max RTF {r['max_rtf']:.2f}, "
              f"guard {100 * r['guard_fraction']:.1f} %")  # fmt: skip
    print(f"wrote {out / 'tuned.toml'}, {out / 'tuning.json'}, {out / 'convergence.png'}")
    return 0


def _check_scheduler(address: str) -> None:
    """A Dask scheduler address: ``scheme://host:port`` (tcp, tls, ws, wss, ucx) or ``host:port``."""
    import re

    if not re.fullmatch(r"((tcp|tls|ws|wss|ucx)://)?[A-Za-z0-9_.\-\[\]:]+:\d{1,5}", address):
        raise ScenarioError(
            "--scheduler", [f"{address!r}: expected a Dask scheduler address like tcp://host:8786"]
        )


def _cmd_check(args) -> int:
    from . import cosim, scenario

    if scenario.is_sweep_file(args.scenario):
        from . import sweep as sw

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


def _cmd_export_ssp(args) -> int:
    from . import scenario, ssp_export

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


def _overwrite(p) -> None:
    p.add_argument(
        "--overwrite", action="store_true", help="clear the output folder first (only one pneucosim wrote)"
    )


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="pneucosim", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("build", help="build the FMUs (default into fmus/build/)")
    p.add_argument("--out", help="folder for the FMUs")
    p.set_defaults(func=_cmd_build)

    p = sub.add_parser("run", help="co-simulate a scenario and write results, metrics and a report")
    p.add_argument("scenario", help="scenario TOML file")
    p.add_argument("--out", help="output folder, new or empty (default runs/<scenario>-<timestamp>/)")
    _overwrite(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    p.set_defaults(func=_cmd_run)

    p = sub.add_parser("reference", help="solve the scenario's closed loop as one ODE (solve_ivp)")
    p.add_argument("scenario")
    p.add_argument("--out", help="output folder (default runs/<scenario>-reference-<timestamp>/)")
    _overwrite(p)
    p.add_argument("--method", default="DOP853", choices=["DOP853", "RK45", "LSODA", "Radau", "BDF"])
    p.add_argument("--rtol", type=float, default=1e-10)
    p.add_argument(
        "--integrator",
        default="native",
        choices=["native", "scipy"],
        help="DOP853 in the compiled kernels (default, where they load) or scipy's solve_ivp",
    )
    p.add_argument(
        "--baseline", metavar="DIR", help="also write the downsampled regression baseline into DIR"
    )
    p.set_defaults(func=_cmd_reference)

    p = sub.add_parser("regress", help="co-simulation error vs step size against the reference")
    p.add_argument("scenario")
    p.add_argument(
        "--steps", help="comma-separated communication steps [s] (default: the scenario's [regress])"
    )
    p.add_argument(
        "--horizon", type=float, help="simulated time [s] (default: the scenario's [regress] horizon)"
    )
    p.add_argument(
        "--threshold",
        action="append",
        metavar="VAR=MAX",
        help="fail (exit 1) if the max error of VAR at the smallest step exceeds MAX; repeatable",
    )
    p.add_argument(
        "--methods",
        action="store_true",
        help="also compare fixed-step ZOH, fixed-step linear extrapolation and the adaptive step",
    )
    p.add_argument("--out", help="output folder")
    _overwrite(p)
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=_cmd_regress)

    p = sub.add_parser("compare", help="run every controller variant on a scenario and compare them")
    p.add_argument("scenario")
    p.add_argument(
        "--variants", help="comma-separated (default: passive,backstepping,back_cfc,back_ppf,proposed,lqr)"
    )
    p.add_argument("--out", help="output folder")
    _overwrite(p)
    p.add_argument("--readme", help="update the generated comparison block of this page (docs/results.md)")
    p.add_argument("--no-reference", action="store_true", help="skip the monolithic reference per variant")
    p.add_argument("--tuned", help="one more row: the controller with this scenario file's parameters")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=_cmd_compare)

    p = sub.add_parser("sweep", help="run a parameter sweep or Monte Carlo study on Dask")
    p.add_argument("sweep", help="sweep TOML file")
    p.add_argument("--workers", type=int, help="local worker processes (default: one per core)")
    p.add_argument("--scheduler", help="address of an existing Dask scheduler, e.g. tcp://host:8786")
    p.add_argument("--out", help="output folder; re-running the same sweep into it resumes")
    p.add_argument("--overwrite", action="store_true", help="clear the folder first: start the sweep afresh")
    p.add_argument("--retry-failed", action="store_true", help="on resume, run the cases that failed again")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=_cmd_sweep)

    p = sub.add_parser("tune", help="tune controller parameters for a robust objective, on Dask")
    p.add_argument("spec", help="a scenario (with --params) or a tuning file (TOML)")
    p.add_argument("--params", help="comma-separated controller parameters to tune (default bounds)")
    p.add_argument("--budget", type=int, help="evaluations, about (default 200, or the file's)")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument(
        "--min-adaptation",
        type=float,
        help="least relative movement of |theta_G| each run must show (default 0.05; 0: no constraint)",
    )
    p.add_argument("--workers", type=int, help="local Dask worker processes (default: one per CPU)")
    p.add_argument("--scheduler", help="address of a running Dask scheduler (instead of local workers)")
    p.add_argument("--out", required=True, help="output folder; the same tuning into it resumes")
    p.add_argument("--overwrite", action="store_true", help="clear the output folder first")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=_cmd_tune)

    p = sub.add_parser("check", help="validate a scenario (or sweep) file and its system, run nothing")
    p.add_argument("scenario")
    p.set_defaults(func=_cmd_check)

    p = sub.add_parser("export-ssp", help="write the scenario's system as a standard SSP archive")
    p.add_argument("scenario")
    p.add_argument("--out", required=True, help="the .ssp file to write")
    p.set_defaults(func=_cmd_export_ssp)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = make_parser()
    args = parser.parse_args(argv)
    try:
        native.mode()  # a PNEUCOSIM_KERNELS the kernels do not know is refused before any work
        with STOP:  # signals ask to stop; a command stops at its next safe point (runfolder.py)
            code = args.func(args)
            checkpoint()  # a signal at the very end still says so in the exit status
            return code
    except (ScenarioError, ParameterError, FmuRefused, native.KernelError) as exc:
        print(f"pneucosim: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except CosimError as exc:
        print(f"pneucosim: simulation failed: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except Interrupted as exc:
        print(f"pneucosim: {exc}", file=sys.stderr)
        return exc.code
    except KeyboardInterrupt:
        print("pneucosim: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


def entry() -> None:
    """Console-script entry: run, then leave without running library destructors if FMUs were loaded.

    A pythonfmu binary's static destructors can abort the interpreter's shutdown ("free(): corrupted unsorted
    chunks") once numpy was imported inside it; the work is done and written by then, so the process ends
    with ``os._exit`` and the command's own exit status.
    """
    with STOP:  # held from here to the exit, so that no signal finds the default handler back
        code = main()
        STOP.ignore_from_now()
    fmi = sys.modules.get("pneucosim.orchestrator.fmi")
    if fmi is not None and fmi._next_env:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":
    entry()
