"""The ``pneucosim`` sub-commands that run many cases on Dask: sweep and tune."""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path

from ..engine.errors import EXIT_FAILED, ScenarioError
from ..engine.runfolder import RunFolder
from ..studies.tasks import SchedulerLost, check_scheduler_answers, scenario_payload
from .commands import Progress, default_out


def cmd_sweep(args) -> int:
    from ..studies import sweep as sw  # lazy: numpy and the sweep load only for `sweep`

    sweep = sw.load(args.sweep)
    _check_cluster(args)
    out = Path(args.out) if args.out else default_out(f"{sweep.path.stem}")
    sw.check_axes(sweep)
    if args.scheduler is not None:
        check_scheduler_answers(args.scheduler)
    context = sw.context(sweep)
    # a changed sweep into its own folder resumes: each case's identity says which results still hold
    folder = RunFolder(
        out,
        "sweep",
        overwrite=args.overwrite,
        resume=True,
        spec=sw.specification(sweep, context),
        same_spec_only=False,
    )
    try:
        with folder:
            n_cases = len(sweep.cases())
            done = len(sw.resumable(sw.read_rows(out), sweep, context, retry_failed=args.retry_failed))
            if not args.quiet:
                print(f"{n_cases} cases ({done} already in {out}), on {_where(args)}", file=sys.stderr)
            rows = sw.run(
                sweep,
                out,
                workers=args.workers,
                scheduler=args.scheduler,
                progress=Progress("sweep", not args.quiet),
                retry_failed=args.retry_failed,
            )
    except SchedulerLost as exc:
        return _scheduler_lost(exc, "sweep", out / "cases.jsonl", "cases")
    failed = [r for r in rows if r["status"] != "ok"]
    print(f"wrote {out / 'sweep.csv'}: {len(rows)} cases, {len(failed)} not ok")
    for r in failed[:10]:
        print(f"  case {r['case']} {r['status']}: {r['error']}", file=sys.stderr)
    return 0


def cmd_tune(args) -> int:
    from ..studies import tune_search  # lazy: only `tune` needs it

    _check_cluster(args)
    t = _tuning(args)
    out = Path(args.out)
    if args.scheduler is not None:
        check_scheduler_answers(args.scheduler)
    payload = scenario_payload(t.base)
    folder = RunFolder(
        out,
        "tune",
        overwrite=args.overwrite,
        resume=True,
        log=tune_search.LOG,
        spec=tune_search.specification(t, payload),
    )
    try:
        with folder:
            if not args.quiet:
                print(
                    f"tuning {', '.join(p.name for p in t.params)} of {t.base.name}: about {t.budget} "
                    f"evaluations (co-simulation at h and h/{t.finer}{', reference' if t.reference else ''}), "
                    f"on {_where(args)}",
                    file=sys.stderr,
                )
            summary = tune_search.run(
                t, out, workers=args.workers, scheduler=args.scheduler, quiet=args.quiet, payload=payload
            )
    except SchedulerLost as exc:
        return _scheduler_lost(exc, "tuning", out / tune_search.LOG, "evaluations")
    except tune_search.TuningFailed as exc:  # metadata.json says failed, with this reason
        print(
            f"pneucosim: the tuning failed: {exc} (evaluations kept in {out / tune_search.LOG})",
            file=sys.stderr,
        )
        return EXIT_FAILED
    best = ", ".join(f"{k} = {v:.6g}" for k, v in summary["best"].items())
    print(f"best: {best}; robust score {summary['score']:.4g}")
    for label, r in (summary["runs"] or {}).items():
        print(f"  {label}: RMS acc. {r['rms_acceleration']:.4f} m/s², max RTF {r['max_rtf']:.2f}, "
              f"guard {100 * r['guard_fraction']:.1f} %")  # fmt: skip
    _print_road_set(summary.get("road_set"))
    print(f"wrote {out / 'tuned.toml'}, {out / 'tuning.json'}, {out / 'convergence.png'}")
    return 0


def _print_road_set(road_set: dict | None) -> None:
    """The best candidate on each case of a road set beside the passive car, held-out cases apart."""
    if not road_set:
        return
    from ..studies.limits import KINDS, SHORT  # lazy: as the studies are

    def events(r: dict) -> str:
        found = [f"{SHORT[e]} {r[k]}" for e, k, _ in KINDS if r.get(k)]
        return ", ".join(found) or "no limit event"

    for set_, title in (("case", "road set"), ("held_out", "held out (never seen by the search)")):
        if road_set.get(set_):
            print(f"  {title}: RMS acc. tuned / passive [m/s²]")
        for name, row in (road_set.get(set_) or {}).items():
            tuned, passive = row["tuned"], row["passive"]
            if row["ratio"] is None:
                print(f"    {name}: failed: {tuned.get('error', '')}")
                continue
            print(f"    {name}: {tuned['rms_acceleration']:.4f} / {passive['rms_acceleration']:.4f} = "
                  f"{row['ratio']:.3f}; tuned: {events(tuned)}; passive: {events(passive)}")  # fmt: skip


def _tuning(args):
    """The tuning ``tune`` runs: a tuning file's, with the options given overriding its settings, or one of
    a scenario and ``--params``."""
    from ..studies import tune  # lazy: only `tune` needs it

    overrides = {"budget": args.budget, "seed": args.seed, "min_adaptation": args.min_adaptation}
    if tune.is_tuning_file(args.spec) or _names_a_base(args.spec):  # a tuning file
        if args.params:
            raise ScenarioError("--params", [f"{args.spec}: a tuning file names its parameters itself"])
        return tune.load(args.spec, overrides)
    if args.params:
        return tune.from_command_line(
            args.spec,
            args.params,
            200 if args.budget is None else args.budget,
            1 if args.seed is None else args.seed,
            args.min_adaptation,
        )
    raise ScenarioError("--params", ["a scenario needs --params NAME[,NAME...] (or give a tuning file)"])


def _check_cluster(args) -> None:
    """``--workers`` at least 1 and ``--scheduler`` an address, or ``ScenarioError`` (before any work)."""
    if args.workers is not None and args.workers < 1:
        raise ScenarioError("--workers", [f"{args.workers}: must be >= 1"])
    if args.scheduler is not None:
        _check_scheduler(args.scheduler)


def _where(args) -> str:
    """Where the cases run, for the opening line: the scheduler's address or the local cluster."""
    return args.scheduler or f"a local cluster of {args.workers or os.cpu_count()} worker processes"


def _names_a_base(path) -> bool:
    from ..studies.sweep_file import is_sweep_file  # lazy: it loads numpy; only `tune` asks

    return is_sweep_file(path)


def _scheduler_lost(exc: SchedulerLost, what: str, log: Path, items: str) -> int:
    """The message for a scheduler lost mid-way (exit 1): what happened, what is kept, how to resume."""
    try:
        kept = sum(1 for line in log.read_text().splitlines() if line.strip())
    except OSError:
        kept = 0
    print(
        f"pneucosim: the {what} stopped: it {exc}.\n"
        f"  Kept in {log}: the {kept} {items if kept != 1 else items[:-1]} finished before (none is recorded "
        "as failed for this).\n"
        f"  To resume, run the same command again: with --scheduler at a scheduler that runs, or without "
        "--scheduler for a local cluster; only what is not in the log runs.",
        file=sys.stderr,
    )
    return EXIT_FAILED


def _check_scheduler(address: str) -> None:
    """A Dask scheduler address: ``scheme://host:port`` (tcp, tls, ws, wss, ucx) or ``host:port``."""
    if not re.fullmatch(r"((tcp|tls|ws|wss|ucx)://)?[A-Za-z0-9_.\-\[\]:]+:\d{1,5}", address):
        raise ScenarioError(
            "--scheduler", [f"{address!r}: expected a Dask scheduler address like tcp://host:8786"]
        )
