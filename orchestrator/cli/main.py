"""``pneucosim`` command line. Each sub-command is a thin layer over a library function.

Exit status: 0 success, 1 the simulation failed (results so far are written and marked incomplete),
2 bad input (scenario, file or option), 130 interrupted.
"""

from __future__ import annotations

# Only light modules in the module body: the console script imports this module before ``entry`` runs, so
# everything heavy is imported inside ``main``.
import argparse
import os
import signal
import sys
from importlib import import_module

from ... import _SIGNALS, _leave_at_once  # the console script's signal handling from its first line

#: exit statuses (``orchestrator/engine/errors.py`` names them too; repeated here so that this module imports nothing)
EXIT_BAD_INPUT, EXIT_FAILED, EXIT_INTERRUPTED = 2, 1, 130


def _overwrite(p) -> None:
    p.add_argument(
        "--overwrite", action="store_true", help="clear the output folder first (only one pneucosim wrote)"
    )


def _one_scenario(sub) -> None:
    """Build, run and reference: one scenario in this process."""
    p = sub.add_parser("build", help="build the FMUs (default into fmus/build/)")
    p.add_argument(
        "--out", help="folder for the FMUs (default fmus/build/, with --native fmus/build/native/)"
    )
    p.add_argument(
        "--native",
        action="store_true",
        help="the native C FMUs instead: no Python at run time; linux64 and win64 binaries and sources/",
    )
    p.add_argument(
        "--strict", action="store_true", help="fail where a binary cannot be built (win64 needs mingw-w64)"
    )
    p.set_defaults(func=_command("commands", "cmd_build"))

    p = sub.add_parser("run", help="co-simulate a scenario and write results, metrics and a report")
    p.add_argument("scenario", help="scenario TOML file")
    p.add_argument("--out", help="output folder, new or empty (default runs/<scenario>-<timestamp>/)")
    _overwrite(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    p.add_argument(
        "--strict",
        action="store_true",
        help="physical-limit events (wheel lift-off, travel beyond a stop, bellow pressure out of range) "
        "fail the run (exit 1, results kept), as [limits] strict = true does",
    )
    p.set_defaults(func=_command("commands", "cmd_run"))

    p = sub.add_parser(
        "reference", help="solve the scenario's closed loop as one ODE (DOP853, compiled; or solve_ivp)"
    )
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
    p.set_defaults(func=_command("commands", "cmd_reference"))


def _studies(sub) -> None:
    """Regress and compare: a scenario against the reference, the variants side by side."""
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
    p.set_defaults(func=_command("commands", "cmd_regress"))

    p = sub.add_parser("compare", help="run every controller variant on a scenario and compare them")
    p.add_argument("scenario")
    p.add_argument(
        "--variants", help="comma-separated (default: passive,backstepping,back_cfc,back_ppf,proposed,lqr)"
    )
    p.add_argument("--out", help="output folder")
    _overwrite(p)
    p.add_argument("--readme", help="update the generated comparison block of this page (docs/results.md)")
    p.add_argument("--no-reference", action="store_true", help="skip the monolithic reference per variant")
    p.add_argument("--tuned", action="append", help="one more row: the controller with this scenario file's "
                   "parameters (repeat for more rows: a tuned proposed controller, a tuned LQR)")  # fmt: skip
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=_command("commands", "cmd_compare"))


def _on_dask(sub) -> None:
    """Sweep and tune: many cases on Dask."""
    p = sub.add_parser("sweep", help="run a parameter sweep or Monte Carlo study on Dask")
    p.add_argument("sweep", help="sweep TOML file")
    p.add_argument("--workers", type=int, help="local worker processes (default: one per core)")
    p.add_argument("--scheduler", help="address of an existing Dask scheduler, e.g. tcp://host:8786")
    p.add_argument("--out", help="output folder; re-running the same sweep into it resumes")
    p.add_argument("--overwrite", action="store_true", help="clear the folder first: start the sweep afresh")
    p.add_argument("--retry-failed", action="store_true", help="on resume, run the cases that failed again")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=_command("commands_cluster", "cmd_sweep"))

    p = sub.add_parser("tune", help="tune controller parameters for a robust objective, on Dask")
    p.add_argument("spec", help="a scenario (with --params) or a tuning file (TOML)")
    p.add_argument("--params", help="comma-separated controller parameters to tune (default bounds)")
    p.add_argument("--budget", type=int, help="evaluations, about (default 200, or the file's)")
    p.add_argument("--seed", type=int, help="the optimiser's seed (default 1, or the file's)")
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
    p.set_defaults(func=_command("commands_cluster", "cmd_tune"))


def _files(sub) -> None:
    """Check and export-ssp: the files alone."""
    p = sub.add_parser("check", help="validate a scenario (or sweep) file and its system, run nothing")
    p.add_argument("scenario")
    p.set_defaults(func=_command("commands", "cmd_check"))

    p = sub.add_parser("export-ssp", help="write the scenario's system as a standard SSP archive")
    p.add_argument("scenario")
    p.add_argument("--out", required=True, help="the .ssp file to write")
    p.set_defaults(func=_command("commands", "cmd_export_ssp"))

    p = sub.add_parser(
        "export-fmu", help="write the scenario's system as one container FMU (pneucosim's FMUs as native C)"
    )
    p.add_argument("scenario")
    p.add_argument("--out", required=True, help="the .fmu file to write")
    p.set_defaults(func=_command("commands", "cmd_export_fmu"))


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="pneucosim",
        description="Co-simulation of a pneumatic active suspension: build its FMUs, run scenarios, solve the "
        "monolithic reference, compare controllers, sweep and tune on Dask.",
        epilog="exit status: 0 done, 1 the simulation failed (results so far written and marked), 2 bad input, "
        "128 + n a signal (130: Ctrl-C)",
    )
    parser.add_argument("--version", action=_Version, help="print pneucosim's version and exit")
    sub = parser.add_subparsers(dest="command", required=True)
    for add in (_one_scenario, _studies, _on_dask, _files):
        add(sub)
    return parser


def _command(module: str, name: str):
    """The sub-command ``name`` of ``module``, imported when it runs (``--help`` imports nothing)."""

    def run(args) -> int:
        return getattr(import_module(f".{module}", __package__), name)(args)

    return run


class _Version(argparse.Action):
    """``--version``, read from the installed distribution only when asked for."""

    def __init__(self, option_strings, dest, **kwargs):
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"pneucosim {_version()}")
        parser.exit()


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version  # lazy: about 50 ms, for --version only

    try:
        return version("pneucosim")
    except PackageNotFoundError:
        return "0+unknown"


def main(argv: list[str] | None = None) -> int:
    parser = make_parser()
    args = parser.parse_args(argv)
    from ...fmus.numerics import native  # lazy: --help and a usage error load none of these
    from ...fmus.numerics.validation import ParameterError  # lazy: as above
    from ...fmus.wrappers.builder import BuildFailed  # lazy: as above
    from ..engine.errors import CosimError, FmuRefused, ScenarioError  # lazy: as above
    from ..engine.stop_signals import STOP, Interrupted, checkpoint  # lazy: as above

    try:
        native.mode()  # a PNEUCOSIM_KERNELS the kernels do not know is refused before any work
        with STOP:  # signals ask to stop; a command stops at its next safe point (stop_signals.py)
            code = args.func(args)
            checkpoint()  # a signal at the very end still says so in the exit status
            return code
    except (ScenarioError, ParameterError, FmuRefused, native.KernelError) as exc:
        print(f"pneucosim: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except CosimError as exc:
        print(f"pneucosim: simulation failed: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except BuildFailed as exc:
        print(f"pneucosim: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except Interrupted as exc:
        print(f"pneucosim: {exc}", file=sys.stderr)
        return exc.code
    except KeyboardInterrupt:
        print("pneucosim: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


def entry() -> None:
    """Console-script entry: run, then leave without running library destructors if FMUs were loaded.

    The signals are taken over (``pneucosim._leave_at_once``) from the first line of the package, when the
    console script imports it, until ``STOP`` holds them: a Ctrl-C at any moment of the start, imports included,
    exits 130 without a traceback. Before that, the interpreter's own start-up (``site``) is Python's: see
    docs/troubleshooting.md.

    A pythonfmu binary's static destructors could abort the interpreter's shutdown ("corrupted double-linked
    list"); the master now releases what they would release twice (engine/pythonfmu_state.py). Other
    FMUs' destructors are not ours to trust, and the work is done and written by then, so the process
    still ends with ``os._exit`` and the command's own exit status.
    """
    for s in _SIGNALS:  # (already so if the console script imported this module)
        signal.signal(s, _leave_at_once)
    from ..engine.stop_signals import STOP  # after the handlers: a signal while it loads ends the command

    with STOP:  # held from here to the exit, so that no signal finds the default handler back
        try:
            code = main()
        except SystemExit as exc:  # argparse: --help, or a usage error (exit 2)
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else EXIT_BAD_INPUT)
            if not isinstance(exc.code, (int, type(None))):
                print(exc.code, file=sys.stderr)
        if STOP.requested and code in (0, None):  # a signal while Python imported: said, not lost
            print(f"pneucosim: interrupted by {signal.Signals(STOP.signum).name}", file=sys.stderr)
            code = STOP.exit_code()
        STOP.ignore_from_now()
    fmi = sys.modules.get("pneucosim.orchestrator.engine.fmi")
    if fmi is not None and fmi._next_env:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)
