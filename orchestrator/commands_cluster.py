"""The ``pneucosim`` sub-commands that run many cases on Dask: sweep and tune."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from .commands import Progress, default_out
from .engine.errors import ScenarioError
from .engine.runfolder import RunFolder


def cmd_sweep(args) -> int:
    from .studies import sweep as sw

    sweep = sw.load(args.sweep)
    if args.workers is not None and args.workers < 1:
        raise ScenarioError("--workers", [f"{args.workers}: must be >= 1"])
    if args.scheduler is not None:
        _check_scheduler(args.scheduler)
    out = Path(args.out) if args.out else default_out(f"{sweep.path.stem}")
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


def cmd_tune(args) -> int:
    from .studies import tune, tune_search

    if args.workers is not None and args.workers < 1:
        raise ScenarioError("--workers", [f"{args.workers}: must be >= 1"])
    if args.scheduler is not None:
        _check_scheduler(args.scheduler)
    from .engine import scenario

    if scenario.is_sweep_file(args.spec):  # names a base scenario: a tuning file
        if args.params:
            raise ScenarioError("--params", [f"{args.spec}: a tuning file names its parameters itself"])
        t = tune.load(args.spec)
        if args.budget is not None:
            t = tune.Tuning(**{**vars(t), "budget": args.budget})
    elif args.params:
        t = tune.from_command_line(
            args.spec, args.params, 200 if args.budget is None else args.budget, args.seed
        )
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
