"""The signals that end a run early.

SIGINT, SIGTERM and SIGHUP ask the master to stop at the next communication point (and the other commands at
their next safe point: a reference's right-hand side call, a sweep's wait for its cases); what was recorded is
written, the FMUs are freed and the command exits with 128 + the signal number. A second signal raises
``Interrupted`` at once.
"""

from __future__ import annotations

import signal

SIGNALS = tuple(s for s in (signal.SIGINT, signal.SIGTERM, getattr(signal, "SIGHUP", None)) if s is not None)


class Interrupted(BaseException):
    """A signal ended the work; ``code`` is the exit status it calls for (128 + the signal number).

    A ``BaseException``, like ``KeyboardInterrupt``: no ``except Exception`` on the way may take it for an
    error of the work it interrupts."""

    def __init__(self, signum: int):
        super().__init__(f"interrupted by {signal.Signals(signum).name}")
        self.signum = signum
        self.code = 128 + signum


class StopFlag:
    """While active, SIGINT, SIGTERM and SIGHUP set ``signum``: the master polls it between steps and the
    commands at their other safe points (``checkpoint``); a second signal raises ``Interrupted`` at once.
    Raising only there keeps the exception out of code that must not see it: an FMU's Python code (pythonfmu
    would turn it into fmi2Fatal) or the import of a native module. Signals can be caught only in the main
    thread: elsewhere it does nothing."""

    def __init__(self):
        self.signum = None
        self._old = {}
        self._depth = 0  #: nested uses share one activation (the console entry holds it around main)

    @property
    def requested(self) -> bool:
        return self.signum is not None

    def __enter__(self):
        def handler(signum, frame):
            if self.signum is not None:
                raise Interrupted(signum)
            self.signum = signum

        self._depth += 1
        if self._depth > 1:
            return self
        self.signum = None
        for s in SIGNALS:
            try:
                self._old[s] = signal.signal(s, handler)
            except ValueError:  # not the main thread
                break
        return self

    def __exit__(self, *exc):
        self._depth -= 1
        if self._depth:
            return
        for s, old in self._old.items():
            signal.signal(s, old)
        self._old = {}
        # the request belonged to the work this activation held: left set, it would stop every later run
        # of this process at its first communication point (a library user's, or a test's after ``main``)
        self.signum = None

    def ignore_from_now(self) -> None:
        """The work is over: a later signal changes nothing, so leaving restores "ignore", not the default
        (which would kill the process in its last instants, after a complete run)."""
        self._old = {s: signal.SIG_IGN for s in self._old}

    def __call__(self) -> bool:
        return self.requested

    def exit_code(self) -> int:
        return 128 + self.signum


#: the process's one stop flag; ``pneucosim``'s ``main`` holds it active while a command runs
STOP = StopFlag()


def checkpoint() -> None:
    """A safe point: raise ``Interrupted`` if a signal asked to stop."""
    if STOP.signum is not None:
        raise Interrupted(STOP.signum)
