"""One slave's place in the master: value references and buffers prepared once, its outputs read straight
into its slice of the master's vector ``Y``, its inputs gathered from ``Y`` by a prepared index array, held
(zero-order hold) or extrapolated by a polynomial through the last communication points."""

from __future__ import annotations

import ctypes

import numpy as np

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

    def push_from(self, E: np.ndarray):
        """Set the inputs from ``E``, values extrapolated for every signal at once (``Jacobi``)."""
        if not self.n_in:
            return
        E.take(self.src, out=self.u)
        self.slave.set_real(self.in_vr, self.n_in, self.u, self.u_ptr)

    def pull_outputs(self):
        """Read the FMU's outputs into its slice of ``Y``."""
        self.slave.get_real(self.out_vr, self.n_out, self.y, self.y_ptr)
