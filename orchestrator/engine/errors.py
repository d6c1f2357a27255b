"""Typed errors of the orchestrator. The command line turns each into a message and an exit status."""

from __future__ import annotations

#: exit statuses of the command line: the simulation failed (results so far written and marked), bad input
#: (scenario, file or option), interrupted by SIGINT (other signals: 128 + their number)
EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 1, 2, 130


class ScenarioError(ValueError):
    """A scenario, sweep or system file is invalid. ``problems`` lists every problem found in the file."""

    def __init__(self, path, problems: list[str]):
        self.path = str(path)
        self.problems = list(problems)
        lines = "\n".join(f"  - {p}" for p in self.problems)
        super().__init__(f"{self.path}: {len(self.problems)} problem(s):\n{lines}")


class CosimError(RuntimeError):
    """An FMU failed during a co-simulation: names the instance, the FMI call and the simulation time.

    ``code`` is the fault as a name for machines: the FMU's log category for its last error message where
    it gives one (pneucosim's FMUs do: ``bellow_collapse``, ``non_finite_input``, ...), or the master's own
    (``non_finite_output``, with ``variable``; ``step_timeout``); None where nothing says more than the
    FMI status."""

    def __init__(
        self,
        instance: str,
        call: str,
        time: float,
        status: str,
        log: list[str] | None = None,
        *,
        code: str | None = None,
        variable: str | None = None,
    ):
        self.instance, self.call, self.time, self.status = instance, call, time, status
        self.code, self.variable = code, variable
        self.log = list(log or [])
        text = f"{instance}: {call} returned {status} at t = {time:.9g} s"
        if self.log:
            text += "\n" + "\n".join(f"    [{instance}] {m}" for m in self.log)
        super().__init__(text)


class FmuRefused(ValueError):
    """An FMU archive was refused before anything in it was loaded (unsafe paths, not FMI 2.0 CS, ...)."""
