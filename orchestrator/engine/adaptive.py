"""An error-controlled macro step with rollback, for FMI 2.0 slaves that can save and restore their state.

Each attempt from ``t_n`` with step ``h``: save every FMU's state (``fmi2GetFMUstate``), set the inputs to
their polynomial extrapolation at the middle of the step, step all slaves (Jacobi), set the inputs at the
step's end, read the outputs, and compare them with their extrapolation from the previous points. The
difference, scaled by ``atol + rtol*|y|``, estimates the local coupling error (its max over every connected
signal). At most 1 the step is accepted; above, every FMU is restored (``fmi2SetFMUstate``) and the step
retried smaller (a non-finite estimate, from a NaN output, too). The next step comes from a PI controller
(Gustafsson) on the estimate of order ``p = extrapolation order + 1``, between ``h_min`` and ``h_max``, and
never steps over an output point. Time is counted in integer nanoseconds, each step a whole number of them.
``step`` returns the accepted step, so that ``master.stepping_loop`` runs this algorithm as every other.
"""

from __future__ import annotations

import numpy as np

from .master import Algorithm


def _weights(order: int, nodes: tuple[float, float, float], s: float) -> tuple[float, float, float]:
    """Lagrange weights at ``s`` for the first ``order + 1`` of ``nodes`` (time offsets of y_n, y_{n-1}, y_{n-2})."""
    used = nodes[: order + 1]
    w = []
    for i, xi in enumerate(used):
        v = 1.0
        for j, xj in enumerate(used):
            if j != i:
                v *= (s - xj) / (xi - xj)
        w.append(v)
    return tuple(w + [0.0] * (3 - len(w)))


class AdaptiveJacobi(Algorithm):
    """Variable-step Jacobi with extrapolated inputs, local error estimate, rollback and PI step control.
    The initial exchange is the fixed-step algorithms' (``Algorithm.initial_exchange``); its outputs are
    the first points of the extrapolation."""

    name = "adaptive"
    fixed_step = False

    @classmethod
    def from_scenario(cls, sc, slaves):
        return cls(slaves, sc.start_time, sc.stop_time, sc.adaptive, h0=sc.step, interval=sc.output_interval)

    @classmethod
    def output_plan(cls, sc) -> tuple[int, int]:
        """Every accepted point on the output grid is recorded: one row per output interval."""
        return 1, round((sc.stop_time - sc.start_time) / sc.output_interval) + 1

    @classmethod
    def problems(cls, sc) -> list[str]:
        problems = super().problems(sc)
        if sc.rates:
            problems.append(
                "master.algorithm = 'adaptive': multi-rate is not combined with the adaptive step"
            )
        ad = sc.adaptive
        if set(ad) == set(cls.OPTIONS) and all(isinstance(v, (int, float)) for v in ad.values()):
            if ad["h_min"] > ad["h_max"]:
                problems.append(
                    f"master.adaptive.h_min = {ad['h_min']!r}: must not exceed h_max = {ad['h_max']!r}"
                )
            if not ad["safety"] < 1.0:
                problems.append(f"master.adaptive.safety = {ad['safety']!r}: must be < 1")
        return problems

    #: the error control's options (``master.adaptive``) and their defaults
    OPTIONS = {"rtol": 1e-3, "atol": 1e-6, "h_min": 1e-5, "h_max": 4e-3, "safety": 0.9}

    def end_ns(self, sc) -> int:
        return self.stop_ns

    def write_log(self, out_dir) -> None:
        """``steps.csv``: every attempted step, accepted or not."""
        with open(out_dir / "steps.csv", "w") as f:
            f.write('"time","step","error_estimate","accepted"\n')
            f.writelines(f"{t!r},{h!r},{e!r},{int(ok)}\n" for t, h, e, ok, _ in self.steps)

    def __init__(self, slaves, t0: float, stop: float, options: dict, *, h0: float, interval: float):
        super().__init__(slaves, t0, h0)
        self.stop_ns = round(stop * 1e9)
        self.opts = options
        self.h_min_ns = max(1, round(options["h_min"] * 1e9))
        self.h_max_ns = max(self.h_min_ns, round(options["h_max"] * 1e9))
        self.h_ns = min(self.h_max_ns, max(self.h_min_ns, round(h0 * 1e9)))
        self.order = max(int(s.orders.max()) if len(s.orders) else 0 for s in slaves)
        self.p = self.order + 1
        self.steps: list[tuple] = []  #: (t [s], h [s], error estimate, accepted, h [ns])
        self.Y = slaves[0].Y
        # the signals whose coupling error is estimated: every output that feeds an input
        self.watch = np.unique(
            np.concatenate([s.src for s in slaves if len(s.src)] or [np.zeros(0, np.intp)])
        )
        self.t_ns = self.t0_ns  #: the communication point reached [ns]
        self.out_ns = max(1, round(interval * 1e9))
        self.next_out = self.t0_ns + self.out_ns  #: the next output point [ns]
        self.k_out, self.at_output = 0, True  #: output points reached after the first; whether at one
        #: the outputs at the two accepted points before ``t_ns``, their times [ns] (``t_ns`` first), how
        #: many of them there are, and the last accepted error estimate
        self.H1, self.H2 = self.Y.copy(), self.Y.copy()
        self.t_hist, self.avail, self.err_prev = [self.t0_ns] * 3, 0, 1.0

    def initial_exchange(self, sweeps: int | None = None, *, settle: bool = True):
        super().initial_exchange(sweeps, settle=settle)
        np.copyto(self.H1, self.Y)
        np.copyto(self.H2, self.Y)

    def now(self) -> float:
        return self.t_ns / 1e9

    def output_index(self) -> int | None:
        """Observers see the output points only: the ``k``-th of them after the first."""
        return self.k_out if self.at_output else None

    def _push(self, H1, H2, nodes, avail, s: float):
        for io in self.slaves:
            if not io.n_in:
                continue
            eff = np.minimum(io.orders, avail)
            W = np.array([_weights(min(o, avail), nodes, s) for o in range(3)])[eff]
            src = io.src
            np.multiply(W[:, 0], self.Y[src], out=io.u)
            io.u += W[:, 1] * H1[src]
            io.u += W[:, 2] * H2[src]
            io.slave.set_real(io.in_vr, io.n_in, io.u, io.u_ptr)

    def _step_size(self) -> int:
        """The next attempt's step [ns]: the controller's, landing on the next output point without a
        sliver of a step before it."""
        left = min(self.next_out, self.stop_ns) - self.t_ns
        h_ns = min(self.h_ns, left)
        if 0 < left - h_ns < h_ns // 2:  # never more than the controller asked for
            h_ns = (left + 1) // 2
        return h_ns

    def _attempt(self, h_ns: int):
        """One attempt from ``t_ns``: every state saved, inputs extrapolated, all slaves stepped, outputs
        read and compared with their extrapolation. ``(error estimate, t, h, Y at t_n, the saved states)``."""
        Y, H1, H2, t_ns, t_hist, avail = self.Y, self.H1, self.H2, self.t_ns, self.t_hist, self.avail
        t, h = t_ns / 1e9, (t_ns + h_ns) / 1e9 - t_ns / 1e9
        nodes = (0.0, (t_hist[1] - t_ns) / 1e9, (t_hist[2] - t_ns) / 1e9)
        states = [io.slave.get_state() for io in self.slaves]
        Y_n = Y.copy()
        self._push(H1, H2, nodes, avail, 0.5 * h)
        for io in self.slaves:
            io.slave.do_step(t, h)
        # predicted end values of every signal, and the inputs set to them before outputs are read
        W = np.array([_weights(min(self.order, avail), nodes, h)]).ravel()
        predicted = W[0] * Y_n + W[1] * H1 + W[2] * H2
        if self.order:
            self._push(H1, H2, nodes, avail, h)
        for io in self.slaves:
            io.pull_outputs()
        w, opts = self.watch, self.opts
        scale = opts["atol"] + opts["rtol"] * np.maximum(np.abs(Y[w]), np.abs(Y_n[w]))
        err = float(np.max(np.abs(Y[w] - predicted[w]) / scale)) if len(w) else 0.0
        return err, t, h, Y_n, states

    def _reject(self, states, Y_n, h_ns: int, err: float) -> None:
        """Every FMU restored to ``t_n``; the next attempt smaller (a fifth of it where ``err`` is NaN)."""
        for io, st in zip(self.slaves, states):
            io.slave.set_state(st)
        np.copyto(self.Y, Y_n)  # the restored states carry their inputs; the next attempt sets new ones
        fac = max(0.2, self.opts["safety"] * err ** (-1.0 / self.p))
        self.h_ns = max(self.h_min_ns, int(h_ns * min(fac, 0.9)))

    def _next_h(self, h_ns: int, err: float, err_prev: float) -> None:
        """The PI controller (Gustafsson) after an accepted step."""
        if err > 0:
            fac = self.opts["safety"] * err ** (-0.7 / self.p) * err_prev ** (0.4 / self.p)
        else:
            fac = 2.0
        self.h_ns = min(self.h_max_ns, max(self.h_min_ns, int(h_ns * min(2.0, max(0.2, fac)))))

    def step(self) -> int:
        """Attempts from ``t_ns`` until one is accepted, each rejected one rolled back: the accepted step
        [ns]. Past ``h_min`` a step is accepted whatever its estimate."""
        while True:
            h_ns = self._step_size()
            err, t, h, Y_n, states = self._attempt(h_ns)
            ok = err <= 1.0 or h_ns <= self.h_min_ns
            self.steps.append((t, h, err, ok, h_ns))
            if not ok:
                self._reject(states, Y_n, h_ns, err)
            for st, io in zip(states, self.slaves):
                io.slave.free_state(st)
            if ok:
                break
        np.copyto(self.H2, self.H1)
        np.copyto(self.H1, Y_n)
        self.t_hist = [self.t_ns + h_ns, self.t_hist[0], self.t_hist[1]]
        self.avail = min(self.avail + 1, 2)
        self.t_ns += h_ns
        self.n += 1
        self._next_h(h_ns, err, self.err_prev)
        self.err_prev = max(err, 1e-10)
        self.at_output = self.t_ns == self.next_out or self.t_ns == self.stop_ns
        if self.at_output:
            self.k_out += 1
            self.next_out += self.out_ns
        return h_ns

    def summary(self) -> dict:
        acc = [h for _, h, _, ok, _ in self.steps if ok]
        return {
            "accepted": len(acc),
            "rejected": sum(1 for _, _, _, ok, _ in self.steps if not ok),
            "h_min": min(acc) if acc else None,
            "h_median": float(np.median(acc)) if acc else None,
            "h_max": max(acc) if acc else None,
        }
