"""pneucosim: co-simulation of a pneumatic active suspension with an adaptive fuzzy controller.

Four FMI 2.0 Co-Simulation FMUs (plant, valve, controller, road), a master that steps them, the same
equations as one monolithic ODE, studies over them. The command line ``pneucosim`` is a thin layer over
these functions (docs/python-api.md):

>>> import pneucosim
>>> r = pneucosim.run("scenarios/paper-sine.toml", stop_time=2.0)   # co-simulation, in memory
>>> r.signals["plant.z_s"], r.metrics["rms_acceleration"]           # numpy arrays, metrics [SI]
>>> ref = pneucosim.reference("scenarios/paper-sine.toml", stop_time=2.0)
>>> pneucosim.plot([r, ref]).savefig("runs.png")
>>> r = pneucosim.run("scenarios/paper-sine.toml", out="runs/ps")    # a run folder, as the CLI writes
>>> pneucosim.read_run("runs/ps").to_frame()                        # back, as a DataFrame (pandas)

Functions: ``load``, ``run``, ``reference``, ``read_run``, ``compare``, ``regress``, ``plot``, ``build``.
Classes: ``Result`` (a run), ``Table`` (a study's rows), ``Scenario``. Errors: ``ScenarioError`` (bad
input: every problem listed), ``CosimError`` (an FMU failed).

Importing ``pneucosim`` costs nothing: each name loads its modules when first used.
"""

from __future__ import annotations

import _signal  # the C module, loaded with the interpreter (``signal`` itself takes milliseconds to import)
import os as _os
import sys as _sys

#: SIGHUP, SIGINT, SIGTERM: the signals that end a command
_SIGNALS = tuple(n for n in (1, 2, 15) if n != 1 or hasattr(_signal, "SIGHUP"))


def _leave_at_once(signum, frame) -> None:
    """The ``pneucosim`` command's handler until it holds the signals itself (while Python imports it):
    nothing is written yet, so leave now, with 128 + the signal number and one line, not a traceback."""
    names = {1: "SIGHUP", 2: "SIGINT", 15: "SIGTERM"}
    _os.write(2, f"pneucosim: interrupted by {names.get(signum, signum)}\n".encode())
    _os._exit(128 + signum)


# The console script ``pneucosim-cli`` imports this package first: from here on no signal of its start-up
# gives a traceback (orchestrator/cli/main.py takes over). The launcher ``pneucosim`` (orchestrator/bin/) starts it
# with these signals blocked, so that one sent while the interpreter started waits for this handler: unblocked
# here, it ends the command at once. Imported by anything else, the package changes nothing.
if _os.path.basename(getattr(_sys.modules.get("__main__"), "__file__", None) or "") in (
    "pneucosim-cli",
    "pneucosim-cli.exe",
) or getattr(_sys, "orig_argv", [])[1:3] == ["-m", "pneucosim.orchestrator.cli"]:  # or ``python -m``
    for _s in _SIGNALS:
        _signal.signal(_s, _leave_at_once)
    if hasattr(_signal, "pthread_sigmask"):  # (not on Windows)
        _signal.pthread_sigmask(_signal.SIG_UNBLOCK, _SIGNALS)

#: public name -> the module (of this package) that defines it
_EXPORTS = {
    "load": "workflows",
    "run": "workflows",
    "reference": "workflows",
    "compare": "comparisons",
    "regress": "comparisons",
    "build": "building",
    "BuildError": "building",
    "read_run": "results",
    "Result": "results",
    "Table": "results",
    "plot": "plotting",
    "Scenario": "orchestrator.engine.scenario",
    "ScenarioError": "orchestrator.engine.errors",
    "CosimError": "orchestrator.engine.errors",
}
__all__ = ["__version__", *_EXPORTS]


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version  # lazy: about 50 ms, for __version__ only

    try:
        return version("pneucosim")
    except PackageNotFoundError:  # a source tree that was never installed
        return "0+unknown"


def __getattr__(name: str):
    if name == "__version__":
        value = _version()
    elif name in _EXPORTS:
        from importlib import import_module  # lazy: importing the package loads only what the interpreter has

        value = getattr(import_module(f".{_EXPORTS[name]}", __name__), name)
    else:
        raise AttributeError(f"module 'pneucosim' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
