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


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="pneucosim", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("build", help="build the FMUs (default into fmus/build/)")
    p.add_argument("--out", help="folder for the FMUs")
    p.set_defaults(func=_cmd_build)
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
