"""The master driven by in-process mock slaves: orderings with known discrete results, integer time, the
initial exchange, and error paths."""

from __future__ import annotations

import numpy as np
import pytest
from pneucosim.orchestrator.engine.errors import CosimError
from pneucosim.orchestrator.engine.master import GaussSeidel, Jacobi, stepping_loop
from pneucosim.orchestrator.engine.recorder import Recorder
from pneucosim.orchestrator.engine.slave_io import SlaveIO


class MockSlave:
    """x' = k*u integrated exactly over a step with u held; output y = x (plus a feedthrough d*u)."""

    def __init__(self, name, x0, k, d=0.0, fail_at=None):
        self.name, self.x, self.k, self.d = name, x0, k, d
        self.u = 0.0
        self.times, self.steps = [], []
        self.fail_at = fail_at

    def buffers(self, names):
        return list(names), len(names), np.zeros(len(names)), None

    def set_real(self, vrs, n, values, ptr):
        if n:
            self.u = float(values[0])

    def get_real(self, vrs, n, values, ptr):
        if n:
            values[0] = self.x + self.d * self.u

    def do_step(self, t, h):
        if self.fail_at is not None and t >= self.fail_at:
            raise CosimError(self.name, "fmi2DoStep", t, "fmi2Error", ["boom"])
        self.times.append(t)
        self.steps.append(h)
        self.x += self.k * h * self.u


def _system(alg_cls, h=0.1, **kw):
    """Oscillator split in two slaves: x' = v (A), v' = -x (B)."""
    a = MockSlave("A", 1.0, 1.0, **kw.get("a", {}))
    b = MockSlave("B", 0.0, -1.0, **kw.get("b", {}))
    ios = [SlaveIO(a, ["u"], [1], ["y"], 0), SlaveIO(b, ["u"], [0], ["y"], 1)]
    Y = np.zeros(2)
    for io in ios:
        io.bind(Y)
    alg = alg_cls(ios, 0.0, h)
    alg.initial_exchange()
    return alg, a, b, Y


def test_jacobi_is_explicit_euler():
    alg, a, b, Y = _system(Jacobi)
    for n in range(50):
        alg.step(n)
    M = np.array([[1.0, 0.1], [-0.1, 1.0]])  # x+ = x + h v, v+ = v - h x
    expected = np.linalg.matrix_power(M, 50) @ [1.0, 0.0]
    np.testing.assert_allclose([a.x, b.x], expected, rtol=1e-13)


def test_gauss_seidel_is_symplectic_euler_in_listed_order():
    alg, a, b, Y = _system(GaussSeidel)
    for n in range(50):
        alg.step(n)
    M = np.array([[1.0, 0.1], [-0.1, 1.0 - 0.01]])  # x+ = x + h v, v+ = v - h x+
    expected = np.linalg.matrix_power(M, 50) @ [1.0, 0.0]
    np.testing.assert_allclose([a.x, b.x], expected, rtol=1e-13)
    # symplectic Euler keeps x^2 + v^2 bounded; explicit Euler grows it by (1 + h^2) per step
    assert abs(a.x**2 + b.x**2 - 1.0) < 0.06


def test_time_is_counted_in_integer_nanoseconds():
    alg, a, b, Y = _system(Jacobi, h=0.1)
    for n in range(1000):
        alg.step(n)
    assert a.times[-1] == 999 * 100_000_000 / 1e9 == 99.9
    assert all(t0 + h == t1 for t0, h, t1 in zip(a.times, a.steps, a.times[1:]))
    accumulated = 0.0
    for _ in range(1000):
        accumulated += 0.1
    assert accumulated != 100.0 and alg.time(1000) == 100.0


def test_initial_exchange_propagates_feedthrough_chain():
    # B's output depends directly on its input (d = 1): after the exchange B sees A's initial output
    alg, a, b, Y = _system(Jacobi, b={"d": 1.0})
    assert Y[0] == 1.0 and b.u == 1.0 and Y[1] == 0.0 + 1.0 * 1.0


def test_recorder_and_loop_sample_every_k_steps(tmp_path):
    alg, a, b, Y = _system(Jacobi)
    rec = Recorder(tmp_path / "r.csv", ["A.y", "B.y"], [0, 1], every=5, n_rows=11, flush_rows=3)
    done = stepping_loop(alg, 50, [rec])
    rec.close()
    assert done == 50 and rec.rows == 11
    from fmpy.util import read_csv

    back = read_csv(tmp_path / "r.csv")
    np.testing.assert_array_equal(back["time"], [k * 0.5 for k in range(11)])
    np.testing.assert_array_equal(back["A.y"], rec.result()["A.y"])


def test_stop_request_ends_at_a_communication_point():
    alg, a, b, Y = _system(Jacobi)
    calls = iter([False] * 7 + [True] * 100)
    assert stepping_loop(alg, 50, [], stop=lambda: next(calls)) == 7


def test_failure_names_instance_call_and_time():
    alg, a, b, Y = _system(Jacobi, b={"fail_at": 0.25})
    with pytest.raises(CosimError) as info:
        stepping_loop(alg, 50, [])
    err = info.value
    assert (err.instance, err.call, err.status) == ("B", "fmi2DoStep", "fmi2Error")
    assert err.time == pytest.approx(0.3)
    assert "boom" in str(err)
