"""The co-simulation master: slaves, stepping algorithms and observers, in libcosim's three roles.

- ``SlaveIO`` binds one ``FmuSlave`` to the master's value buffers. All outputs the system uses live in one
  vector ``Y``; each slave reads its outputs straight into its slice of ``Y`` and gathers its inputs from
  ``Y`` with a prepared index array. Value references and buffers are prepared once: no lookups by name
  while stepping.
- ``Algorithm`` is a template: ``step()`` advances from the communication point reached to the next and
  returns the step it took [ns] (libcosim's ``algorithm::do_step`` returns its step size), so that
  ``stepping_loop`` runs every algorithm, the variable-step one included. Fixed-step algorithms count time
  in integer nanoseconds, ``t_n = (t0_ns + n*h_ns)/1e9``, never accumulated, through ``_step_impl``
  (``fixed_step.Jacobi`` and ``fixed_step.GaussSeidel``; ``adaptive.AdaptiveJacobi`` steps by its own).
- Observers (``recorder.Recorder``) see ``Y`` at each communication point the algorithm marks as one.

The initial exchange is done properly: parameters and start values are set, and in Initialization Mode the
outputs are propagated through the connections in signal-flow order (as many sweeps as there are slaves, so
chains of direct feedthrough settle) before ``fmi2ExitInitializationMode``, and once more after it.
"""

from __future__ import annotations

import numpy as np

from .errors import CosimError
from .slave_io import SlaveIO, lagrange


class Algorithm:
    """Fixed base communication step ``h`` from ``t0``; subclasses implement ``_step_impl``.

    Every algorithm, fixed-step or not, is built from the scenario (``from_scenario``), says how its output
    is sampled (``output_plan``), runs to the end in ``stepping_loop`` (``run``) and knows what it may be
    combined with (``problems``, which the scenario checks); ``engine.make_algorithm`` is the one factory.
    A variable-step algorithm overrides ``step``, ``now``, ``output_index`` and ``end_ns``."""

    name = "abstract"
    fixed_step = True
    #: whether the "connection-order" exchange (``exchange_plan``) is honoured
    connection_order = False

    @classmethod
    def from_scenario(cls, sc, slaves: list[SlaveIO]):
        return cls(slaves, sc.start_time, sc.step)

    @classmethod
    def output_plan(cls, sc) -> tuple[int, int]:
        """``(record every k base steps, rows of output)``."""
        every = round(sc.output_interval / sc.step)
        return every, sc.n_steps // every + 1

    @classmethod
    def problems(cls, sc) -> list[str]:
        """What of the scenario's master options this algorithm cannot honour."""
        problems, single_rate = [], not sc.rates
        if sc.exchange == "connection-order" and (
            not cls.connection_order or not single_rate or sc.extrapolate or sc.extrapolation != "zoh"
        ):
            problems.append(
                "master.exchange = 'connection-order': only for single-rate \"jacobi\" with zero-order hold"
            )
        if sc.time_grid == "products" and (not cls.fixed_step or not single_rate):
            problems.append(
                'master.time = \'products\': only for a fixed single-rate step ("jacobi", "gauss-seidel")'
            )
        return problems

    def run(self, sc, observers, *, stop=None, progress=None, names=None) -> bool:
        """Step to the scenario's end or a stop (``stepping_loop``); True where the end was reached. Where
        the run stands (``n``, ``now()``) is the algorithm's, also after a failure."""
        end_ns = self.end_ns(sc)
        done = stepping_loop(self, end_ns, observers, stop=stop, progress=progress, names=names)
        return done == end_ns - self.t0_ns

    def end_ns(self, sc) -> int:
        """Where the scenario's run ends [ns]: after its ``n_steps`` base steps."""
        return self.t0_ns + sc.n_steps * self.h_ns

    def summary(self) -> dict | None:
        """What the run did, for ``metadata.json`` (under the algorithm's name), or None."""
        return None

    def write_log(self, out_dir) -> None:
        """Files of the algorithm's own beside ``results.csv`` (none here)."""

    def __init__(self, slaves: list[SlaveIO], t0: float, h: float):
        self.slaves = slaves
        self.t0, self.h = t0, h
        # time is an integer count of nanoseconds, as in libcosim (and the FMI 3 convention), so that
        # t_n = (t0_ns + n*h_ns)/1e9 is the same double in every tool that counts time this way
        self.t0_ns, self.h_ns = round(t0 * 1e9), round(h * 1e9)
        self.history = None  #: (H1, H2, available points) when some input extrapolates
        #: "connection-order" exchange: [(destination, [its sources])] in the order of the connections
        self.exchange_plan = None
        #: "nanoseconds": t_n = (t0_ns + n*h_ns)/1e9, each step t_{n+1} - t_n (libcosim); "products":
        #: t_n = t0 + n*h, each step h (fmpy's simulate_fmu and both container FMUs count time so)
        self.time_grid = "nanoseconds"
        self.n = 0  #: communication steps taken: the algorithm stands at ``t_n``

    def time(self, n: int) -> float:
        """``t_n`` [s] from the integer step count."""
        if self.time_grid == "products":
            return self.t0 + n * self.h
        return (self.t0_ns + n * self.h_ns) / 1e9

    def now(self) -> float:
        """The communication point reached [s]."""
        return self.time(self.n)

    def output_index(self) -> int | None:
        """The observers' index of the communication point reached, None where they do not see it: here
        every point, ``n`` (the recorder keeps every k-th)."""
        return self.n

    def initial_exchange(self, sweeps: int | None = None, *, settle: bool = True):
        """Propagate outputs through the connections in signal-flow order: ``sweeps`` passes (default: one
        per slave, so chains of direct feedthrough settle), then, if ``settle``, every input is set once more
        from the final outputs."""
        for _ in range(sweeps or len(self.slaves)):
            for s in self.slaves:
                s.push_inputs()
                s.pull_outputs()
        if settle:
            for s in self.slaves:
                s.push_inputs()
        if any(s.extrapolates for s in self.slaves):
            Y = self.slaves[0].Y
            self.history = [Y.copy(), Y.copy(), 0]
            self.uniform = self._uniform_weights()
            self._E, self._T = np.empty_like(Y), np.empty_like(Y)

    #: where every input of every slave extrapolates with one order at rate 1: (available points, "mid" or
    #: "end") -> the three weights, so that the extrapolation is computed once for all signals; else None
    uniform = None

    def _uniform_weights(self):
        fed = [s for s in self.slaves if s.n_in]
        orders = {int(o) for s in fed for o in s.orders}
        if len(orders) != 1 or any(s.rate != 1 for s in self.slaves) or 0 in orders:
            return None
        (order,) = orders
        return {
            (avail, where): lagrange(min(order, avail), at)
            for avail in (0, 1, 2)
            for where, at in (("mid", 0.5), ("end", 1.0))
        }

    def extrapolated(self, where: str) -> np.ndarray:
        """``w0*Y + w1*H1 + w2*H2`` for every signal (the uniform weights): the same operations, in the same
        order, as ``SlaveIO.push_inputs`` does per input."""
        H1, H2, avail = self.history
        w0, w1, w2 = self.uniform[(avail, where)]
        E, T = self._E, self._T
        np.multiply(w0, self.slaves[0].Y, out=E)
        np.multiply(w1, H1, out=T)
        np.add(E, T, out=E)
        np.multiply(w2, H2, out=T)
        np.add(E, T, out=E)
        return E

    def step(self) -> int:
        """Advance the slaves due at ``n`` from ``t_n`` to ``t_{n+1}``; every slave's step ends on a base time
        point. Returns the step taken [ns] (libcosim's ``algorithm::do_step``)."""
        n = self.n
        t = self.time(n)
        # the step as the difference of the two time points, so that the FMU's t + h lands exactly on
        # t_{n+1} (libcosim passes the same)
        self._step_impl(n, t, self.h if self.time_grid == "products" else self.time(n + 1) - t)
        self.n = n + 1
        return self.h_ns

    def _step_impl(self, n: int, t: float, h: float):
        raise NotImplementedError


def stepping_loop(
    algorithm: Algorithm, until_ns: int, observers, *, stop=None, progress=None, names=None
) -> int:
    """Step ``algorithm`` from its start until ``until_ns`` [ns] (libcosim's ``execution::simulate_until``),
    each step as long as the algorithm says it took; the observers see ``Y`` at every point the algorithm
    marks as theirs (``output_index``).

    Returns the time advanced [ns]. ``stop()`` returning True ends the loop early (Ctrl-C), at a
    communication point; ``progress(done, total)`` [ns] is called once per percent. If ``names`` (one
    ``(instance, variable)`` per entry of ``Y``) is given, a NaN or infinite output stops the run with a
    ``CosimError`` naming it.
    """
    Y = algorithm.slaves[0].Y if algorithm.slaves else np.zeros(0)
    total = until_ns - algorithm.t0_ns
    done = reported = 0
    isfinite = np.isfinite
    for obs in observers:
        obs.observe(algorithm.output_index(), algorithm.now(), Y)
    while done < total:
        if stop is not None and stop():
            break
        done += algorithm.step()
        if names is not None and not isfinite(Y).all():
            i = int(np.nonzero(~isfinite(Y))[0][0])
            inst, var = names[i]
            raise CosimError(inst, "fmi2GetReal", algorithm.now(), f"non-finite output {var} = {float(Y[i])!r}",
                             code="non_finite_output", variable=var)  # fmt: skip
        k = algorithm.output_index()
        if k is not None:
            t = algorithm.now()
            for obs in observers:
                obs.observe(k, t, Y)
        if progress is not None and done * 100 // total > reported:
            reported = done * 100 // total
            progress(done, total)
    return done


__all__ = ["Algorithm", "CosimError", "stepping_loop"]
