"""The fixed-step algorithms over ``master.Algorithm``'s integer time grid: ``Jacobi`` feeds every slave the
outputs of ``t_n`` (multi-rate, input extrapolation and the "connection-order" exchange are its options);
``GaussSeidel`` steps the slaves in the system's signal-flow order, each seeing the outputs its predecessors
already produced for ``t_{n+1}``."""

from __future__ import annotations

import numpy as np

from .master import Algorithm


class Jacobi(Algorithm):
    """Every slave steps with the inputs it was given at ``t_n``; then all outputs are read and every input is
    set from them for the next step.

    Multi-rate: a slave of ``rate`` m steps from ``t_n`` to ``t_{n+m}`` when ``n % m == 0`` and exchanges only
    at its own communication points (its inputs held over its step, its outputs visible from ``t_{n+m}``).
    With every rate 1 this is the single-rate algorithm, operation for operation.
    """

    name = "jacobi"
    connection_order = True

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
        if self.uniform is not None:
            self._step_uniform(slaves, hist, Y)
            return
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

    def _step_uniform(self, slaves, hist, Y):
        """The extrapolating exchange above when every input extrapolates alike at rate 1: the polynomial
        is evaluated once for all signals (the same bits as per input)."""
        E = self.extrapolated("end")
        for s in slaves:
            s.push_from(E)
        H1, H2, avail = hist
        np.copyto(H2, H1)
        np.copyto(H1, Y)
        hist[2] = min(avail + 1, 2)
        for s in slaves:
            s.pull_outputs()
        E = self.extrapolated("mid")
        for s in slaves:
            s.push_from(E)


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
