"""The co-simulation master: slaves, stepping algorithms and observers, in libcosim's three roles.

- ``SlaveIO`` binds one ``FmuSlave`` to the master's value buffers. All outputs the system uses live in one
  vector ``Y``; each slave reads its outputs straight into its slice of ``Y`` and gathers its inputs from
  ``Y`` with a prepared index array. Value references and buffers are prepared once: no lookups by name
  while stepping.
- ``Algorithm`` is a template: ``step(n)`` advances from ``t_n`` to ``t_{n+1}``; time is counted in integer
  nanoseconds, ``t_n = (t0_ns + n*h_ns)/1e9``, never accumulated, through ``_step_impl``. ``Jacobi`` feeds every slave the outputs of
  ``t_n``; ``GaussSeidel`` steps the slaves in the system's signal-flow order, each seeing the outputs its
  predecessors already produced for ``t_{n+1}``.
- Observers (``recorder.Recorder``) see ``Y`` at each communication point.

The initial exchange is done properly: parameters and start values are set, and in Initialization Mode the
outputs are propagated through the connections in signal-flow order (as many sweeps as there are slaves, so
chains of direct feedthrough settle) before ``fmi2ExitInitializationMode``, and once more after it.
"""

from __future__ import annotations

import numpy as np

from .errors import CosimError

#: extrapolation name -> polynomial order through the last 1, 2 or 3 communication points
EXTRAPOLATION = {"zoh": 0, "linear": 1, "quadratic": 2}


def lagrange(order: int, s: float) -> tuple[float, float, float]:
    """Weights of ``(y_n, y_{n-1}, y_{n-2})`` for the polynomial of ``order`` through them, at ``t_n + s*h``."""
    if order == 0:
        return 1.0, 0.0, 0.0
    if order == 1:
        return 1.0 + s, -s, 0.0
    return (s + 1.0) * (s + 2.0) / 2.0, -s * (s + 2.0), s * (s + 1.0) / 2.0


class SlaveIO:
    """One slave's place in the master: its input gather indices and output slice of ``Y``."""

    def __init__(self, slave, inputs: list[str], sources: list[int], outputs: list[str], offset: int):
        self.slave = slave
        self.name = slave.name
        self.inputs, self.outputs = list(inputs), list(outputs)
        self.src = np.asarray(sources, dtype=np.intp)
        self.in_vr, self.n_in, self.u, self.u_ptr = slave.buffers(self.inputs)
        self.out_vr, self.n_out, _, _ = slave.buffers(self.outputs)
        self.offset = offset
        self.rate = 1  #: the slave steps every ``rate`` base steps (multi-rate)
        self.orders = np.zeros(len(self.inputs), dtype=int)  #: extrapolation order per input
        self._weights = None

    def bind(self, Y: np.ndarray):
        import ctypes

        self.Y = Y
        self.y = Y[self.offset : self.offset + self.n_out]
        self.y_ptr = self.y.ctypes.data_as(ctypes.POINTER(ctypes.c_double))

    def set_extrapolation(self, orders):
        """Per-input polynomial order (0 = zero-order hold). Inputs are set to the polynomial's value at the
        middle of the slave's step (the best constant over the step) and, before outputs are read, at its
        end, so that direct-feedthrough outputs belong to the step's end time."""
        self.orders = np.asarray(orders, dtype=int)
        self._weights = None
        if self.orders.any():
            self._weights = {}
            for avail in (0, 1, 2):
                eff = np.minimum(self.orders, avail)
                for where, s in (("mid", 0.5 * self.rate), ("end", 1.0)):
                    w = np.array([lagrange(int(o), s) for o in eff]).T
                    self._weights[(avail, where)] = (w[0].copy(), w[1].copy(), w[2].copy())

    @property
    def extrapolates(self) -> bool:
        return self._weights is not None

    def push_inputs(self, history=None, where: str = "mid"):
        """Set the inputs from ``Y`` (zero-order hold), or extrapolated from ``history = (H1, H2, avail)``."""
        if not self.n_in:
            return
        if history is None or self._weights is None:
            self.Y.take(self.src, out=self.u)
        else:
            H1, H2, avail = history
            w0, w1, w2 = self._weights[(avail, where)]
            src = self.src
            np.multiply(w0, self.Y[src], out=self.u)
            self.u += w1 * H1[src]
            self.u += w2 * H2[src]
        self.slave.set_real(self.in_vr, self.n_in, self.u, self.u_ptr)

    def pull_outputs(self):
        """Read the FMU's outputs into its slice of ``Y``."""
        self.slave.get_real(self.out_vr, self.n_out, self.y, self.y_ptr)


class Algorithm:
    """Fixed base communication step ``h`` from ``t0``; subclasses implement ``_step_impl``.

    Every algorithm, fixed-step or not, is built from the scenario (``from_scenario``), says how its output
    is sampled (``output_plan``), runs to the end (``run``) and knows what it may be combined with
    (``problems``, which the scenario checks); ``engine.make_algorithm`` is the one factory."""

    name = "abstract"
    fixed_step = True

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
            cls.name != "jacobi" or not single_rate or sc.extrapolate or sc.extrapolation != "zoh"
        ):
            problems.append(
                "master.exchange = 'connection-order': only for single-rate \"jacobi\" with zero-order hold"
            )
        if sc.time_grid == "products" and (not cls.fixed_step or not single_rate):
            problems.append(
                'master.time = \'products\': only for a fixed single-rate step ("jacobi", "gauss-seidel")'
            )
        return problems

    def run(self, sc, observers, *, stop=None, progress=None, names=None) -> tuple[bool, int]:
        """Step to the scenario's end or a stop: ``(complete, base steps done)``."""
        done = stepping_loop(self, sc.n_steps, observers, stop=stop, progress=progress, names=names)
        return done == sc.n_steps, done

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

    def time(self, n: int) -> float:
        """``t_n`` [s] from the integer step count."""
        if self.time_grid == "products":
            return self.t0 + n * self.h
        return (self.t0_ns + n * self.h_ns) / 1e9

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

    def step(self, n: int):
        """Advance the slaves due at ``n`` from ``t_n``; every slave's step ends on a base time point."""
        t = self.time(n)
        # the step as the difference of the two time points, so that the FMU's t + h lands exactly on
        # t_{n+1} (libcosim passes the same)
        self._step_impl(n, t, self.h if self.time_grid == "products" else self.time(n + 1) - t)

    def _step_impl(self, n: int, t: float, h: float):
        raise NotImplementedError


class Jacobi(Algorithm):
    """Every slave steps with the inputs it was given at ``t_n``; then all outputs are read and every input is
    set from them for the next step.

    Multi-rate: a slave of ``rate`` m steps from ``t_n`` to ``t_{n+m}`` when ``n % m == 0`` and exchanges only
    at its own communication points (its inputs held over its step, its outputs visible from ``t_{n+m}``).
    With every rate 1 this is the single-rate algorithm, operation for operation.
    """

    name = "jacobi"

    def _step_impl(self, n, t, h):
        slaves = self.slaves
        for s in slaves:
            if n % s.rate == 0:
                s.slave.do_step(t, h if s.rate == 1 else self.time(n + s.rate) - t)
        hist = self.history
        if self.exchange_plan is not None:
            # connection-order exchange: each destination, in the order of its first connection, reads its
            # sources just before its inputs are set, so feedthrough outputs already see the new inputs
            for dst, sources in self.exchange_plan:
                for src in sources:
                    src.pull_outputs()
                dst.push_inputs()
            for s in slaves:
                s.pull_outputs()
            return
        if hist is None:
            for s in slaves:
                if (n + 1) % s.rate == 0:
                    s.pull_outputs()
            for s in slaves:
                if (n + 1) % s.rate == 0:
                    s.push_inputs()
            return
        Y = slaves[0].Y
        for s in slaves:  # feedthrough outputs belong to the step's end: inputs extrapolated to t_{n+1}
            if (n + 1) % s.rate == 0 and s.extrapolates:
                s.push_inputs(hist, "end")
        H1, H2, avail = hist
        np.copyto(H2, H1)
        np.copyto(H1, Y)
        hist[2] = min(avail + 1, 2)
        for s in slaves:
            if (n + 1) % s.rate == 0:
                s.pull_outputs()
        for s in slaves:
            if (n + 1) % s.rate == 0:
                s.push_inputs(hist, "mid")


class GaussSeidel(Algorithm):
    """Slaves step one after another in signal-flow order; each sees its predecessors' new outputs."""

    name = "gauss-seidel"

    @classmethod
    def problems(cls, sc) -> list[str]:
        own = []
        if sc.rates or sc.extrapolation != "zoh" or sc.extrapolate:
            own.append(
                'master.algorithm = \'gauss-seidel\': multi-rate and extrapolation need "jacobi" or "adaptive"'
            )
        return own + super().problems(sc)

    def _step_impl(self, n, t, h):
        for s in self.slaves:
            s.push_inputs()
            s.slave.do_step(t, h)
            s.pull_outputs()


ALGORITHMS = {cls.name: cls for cls in (Jacobi, GaussSeidel)}


def stepping_loop(algorithm: Algorithm, n_steps: int, observers, *, stop=None, progress=None, names=None):
    """Run ``n_steps`` communication steps, observing ``Y`` at every communication point.

    Returns the number of steps completed. ``stop()`` returning True ends the loop early (Ctrl-C);
    ``progress(n, n_steps)`` is called about a hundred times. If ``names`` (one ``(instance, variable)`` per
    entry of ``Y``) is given, a NaN or infinite output stops the run with a ``CosimError`` naming it.
    """
    Y = algorithm.slaves[0].Y if algorithm.slaves else np.zeros(0)
    report_every = max(1, n_steps // 100)
    isfinite = np.isfinite
    for obs in observers:
        obs.observe(0, algorithm.time(0), Y)
    for n in range(n_steps):
        if stop is not None and stop():
            return n
        algorithm.step(n)
        if names is not None and not isfinite(Y).all():
            i = int(np.nonzero(~isfinite(Y))[0][0])
            inst, var = names[i]
            raise CosimError(
                inst,
                "fmi2GetReal",
                algorithm.time(n + 1),
                f"non-finite output {var} = {float(Y[i])!r}",
                code="non_finite_output",
                variable=var,
            )
        for obs in observers:
            obs.observe(n + 1, algorithm.time(n + 1), Y)
        if progress is not None and (n + 1) % report_every == 0:
            progress(n + 1, n_steps)
    return n_steps


__all__ = [
    "ALGORITHMS",
    "Algorithm",
    "CosimError",
    "GaussSeidel",
    "Jacobi",
    "SlaveIO",
    "stepping_loop",
]
