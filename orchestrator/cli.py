"""``pneucosim`` command line. Each sub-command is a thin layer over a library function.

Exit status: 0 success, 1 the simulation failed (results so far are written and marked incomplete),
2 bad input (scenario, file or option), 130 interrupted.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from fmus.validation import ParameterError
from orchestrator.errors import CosimError, FmuRefused, ScenarioError

EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 1, 2, 130


def _cmd_build(args) -> int:
    from fmus import builder

    out = Path(args.out) if args.out else builder.DEFAULT_OUT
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


class StopFlag:
    """Ctrl-C asks the master to stop at the next communication point (a second Ctrl-C aborts)."""

    def __init__(self):
        self.requested = False

    def __enter__(self):
        import signal

        def handler(signum, frame):
            if self.requested:
                raise KeyboardInterrupt
            self.requested = True

        try:
            self._old = signal.signal(signal.SIGINT, handler)
        except ValueError:  # not the main thread
            self._old = None
        return self

    def __exit__(self, *exc):
        import signal

        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)

    def __call__(self) -> bool:
        return self.requested


def _default_out(name: str) -> Path:
    import time

    return Path("runs") / f"{name}-{time.strftime('%Y%m%d-%H%M%S')}"


def _cmd_run(args) -> int:
    from orchestrator import cosim, metrics, report, scenario

    sc = scenario.load(args.scenario)
    out = Path(args.out) if args.out else _default_out(sc.name)
    with StopFlag() as stop:
        result = cosim.simulate(sc, out_dir=out, stop=stop, progress=Progress(sc.name, not args.quiet))
    m = metrics.compute(result.signals)
    m["complete"] = result.complete
    import json

    (out / "metrics.json").write_text(json.dumps(m, indent=2, sort_keys=True) + "\n")
    rep = report.run_report(result, m, out)
    if not args.quiet:
        print(f"wrote {out / 'results.csv'}, {out / 'metrics.json'}, {out / 'metadata.json'}, {rep}")
    if not result.complete:
        print(f"pneucosim: run incomplete: {result.error}", file=sys.stderr)
        print(f"pneucosim: results up to the failure are in {out}", file=sys.stderr)
        return EXIT_INTERRUPTED if stop.requested else EXIT_FAILED
    return 0


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="pneucosim", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("build", help="build the FMUs (default into fmus/build/)")
    p.add_argument("--out", help="folder for the FMUs")
    p.set_defaults(func=_cmd_build)

    p = sub.add_parser("run", help="co-simulate a scenario and write results, metrics and a report")
    p.add_argument("scenario", help="scenario TOML file")
    p.add_argument("--out", help="output folder (default runs/<scenario>-<timestamp>/)")
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    p.set_defaults(func=_cmd_run)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = make_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ScenarioError, ParameterError, FmuRefused) as exc:
        print(f"pneucosim: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except CosimError as exc:
        print(f"pneucosim: simulation failed: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print("pneucosim: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
