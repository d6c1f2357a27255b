"""The master driven by in-process mock slaves: orderings with known discrete results, integer time, the
initial exchange, error paths, and the adaptive step (rollback, output points, rejections) in the same
stepping loop."""

from __future__ import annotations

import numpy as np
import pytest
from pneucosim.orchestrator.engine.adaptive import AdaptiveJacobi
from pneucosim.orchestrator.engine.errors import CosimError
from pneucosim.orchestrator.engine.fixed_step import GaussSeidel, Jacobi
from pneucosim.orchestrator.engine.master import stepping_loop
from pneucosim.orchestrator.engine.recorder import Recorder
from pneucosim.orchestrator.engine.slave_io import SlaveIO


class MockSlave:
    """x' = k*u integrated exactly over a step with u held; output y = x (plus a feedthrough d*u). Its state
    ``(x, u)`` can be saved and restored, as ``fmi2GetFMUstate``/``fmi2SetFMUstate`` do. ``glitch``: the
    do_step calls (0-based) that throw ``x`` off by 1e3, as a step gone wrong would; ``nan_from``: from that
    time on a step makes ``x`` NaN."""

    def __init__(self, name, x0, k, d=0.0, fail_at=None, glitch=(), nan_from=None):
        self.name, self.x, self.k, self.d = name, x0, k, d
        self.u = 0.0
        self.times, self.steps = [], []
        self.fail_at = fail_at
        self.glitch, self.nan_from = set(glitch), nan_from
        self.live_states = 0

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
        self.x += self.k * h * self.u + (1e3 if len(self.times) in self.glitch else 0.0)
        if self.nan_from is not None and t >= self.nan_from:
            self.x = float("nan")
        self.times.append(t)
        self.steps.append(h)

    def get_state(self):
        self.live_states += 1
        return (self.x, self.u)

    def set_state(self, state):
        self.x, self.u = state

    def free_state(self, state):
        self.live_states -= 1


def _system(alg_cls, h=0.1, **kw):
    """Oscillator split in two slaves: x' = v (A), v' = -x (B)."""
    a = MockSlave("A", 1.0, 1.0, **kw.get("a", {}))
    b = MockSlave("B", 0.0, -1.0, **kw.get("b", {}))
    ios = [SlaveIO(a, ["u"], [1], ["y"], 0), SlaveIO(b, ["u"], [0], ["y"], 1)]
    Y = np.zeros(2)
    for io in ios:
        io.bind(Y)
        io.set_extrapolation([kw.get("order", 0)])
    alg = alg_cls(ios, 0.0, h, **kw.get("options", {}))
    alg.initial_exchange()
    return alg, a, b, Y


def _until(alg, n):
    """The end of ``n`` base steps of a fixed-step algorithm [ns]."""
    return alg.t0_ns + n * alg.h_ns


def test_jacobi_is_explicit_euler():
    alg, a, b, Y = _system(Jacobi)
    for _ in range(50):
        assert alg.step() == 100_000_000  # the step it took [ns]
    M = np.array([[1.0, 0.1], [-0.1, 1.0]])  # x+ = x + h v, v+ = v - h x
    expected = np.linalg.matrix_power(M, 50) @ [1.0, 0.0]
    np.testing.assert_allclose([a.x, b.x], expected, rtol=1e-13)


def test_gauss_seidel_is_symplectic_euler_in_listed_order():
    alg, a, b, Y = _system(GaussSeidel)
    for _ in range(50):
        assert alg.step() == 100_000_000  # the step it took [ns]
    M = np.array([[1.0, 0.1], [-0.1, 1.0 - 0.01]])  # x+ = x + h v, v+ = v - h x+
    expected = np.linalg.matrix_power(M, 50) @ [1.0, 0.0]
    np.testing.assert_allclose([a.x, b.x], expected, rtol=1e-13)
    # symplectic Euler keeps x^2 + v^2 bounded; explicit Euler grows it by (1 + h^2) per step
    assert abs(a.x**2 + b.x**2 - 1.0) < 0.06


def test_time_is_counted_in_integer_nanoseconds():
    alg, a, b, Y = _system(Jacobi, h=0.1)
    for _ in range(1000):
        alg.step()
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
    done = stepping_loop(alg, _until(alg, 50), [rec])
    rec.close()
    assert done == 50 * 100_000_000 and alg.n == 50 and rec.rows == 11
    from fmpy.util import read_csv

    back = read_csv(tmp_path / "r.csv")
    np.testing.assert_array_equal(back["time"], [k * 0.5 for k in range(11)])
    np.testing.assert_array_equal(back["A.y"], rec.result()["A.y"])


def test_stop_request_ends_at_a_communication_point():
    alg, a, b, Y = _system(Jacobi)
    calls = iter([False] * 7 + [True] * 100)
    assert stepping_loop(alg, _until(alg, 50), [], stop=lambda: next(calls)) == 7 * alg.h_ns
    assert alg.n == 7 and alg.now() == pytest.approx(0.7)


def test_failure_names_instance_call_and_time():
    alg, a, b, Y = _system(Jacobi, b={"fail_at": 0.25})
    with pytest.raises(CosimError) as info:
        stepping_loop(alg, _until(alg, 50), [])
    err = info.value
    assert (err.instance, err.call, err.status) == ("B", "fmi2DoStep", "fmi2Error")
    assert err.time == pytest.approx(0.3)
    assert "boom" in str(err)
    assert alg.n == 3 and alg.now() == err.time  # where the run stands: the failed step's start


def test_progress_is_reported_once_per_percent_up_to_the_end():
    alg, a, b, Y = _system(Jacobi, h=0.001)
    seen = []
    stepping_loop(alg, _until(alg, 1000), [], progress=lambda done, total: seen.append((done, total)))
    assert len(seen) == 100 and seen[-1] == (10**9, 10**9)
    assert [d for d, _ in seen] == [10 * k * 1_000_000 for k in range(1, 101)]


#: error control for the oscillator: loose enough for a few dozen steps, tight enough to vary them
AD = {"rtol": 1e-3, "atol": 1e-6, "h_min": 1e-9, "h_max": 0.2, "safety": 0.9}


class Log:
    """An observer that keeps what it is shown: ``(index, time, Y)``."""

    def __init__(self):
        self.seen = []

    def observe(self, n, t, Y):
        self.seen.append((n, t, Y.copy()))


class Replay(AdaptiveJacobi):
    """The adaptive step made to take the given steps [ns], in order, in place of its controller's."""

    def __init__(self, *args, steps, **kw):
        super().__init__(*args, **kw)
        self.planned = iter(steps)

    def _step_size(self):
        return next(self.planned)


def _adaptive(cls=AdaptiveJacobi, *, stop=2.0, interval=0.25, order=1, a=None, b=None, tol=None, **kw):
    """The oscillator of ``_system`` under the adaptive step (``AD``, ``tol`` its rtol and atol), extrapolating
    with ``order``."""
    sa, sb = MockSlave("A", 1.0, 1.0, **(a or {})), MockSlave("B", 0.0, -1.0, **(b or {}))
    ios = [SlaveIO(sa, ["u"], [1], ["y"], 0), SlaveIO(sb, ["u"], [0], ["y"], 1)]
    Y = np.zeros(2)
    for io in ios:
        io.bind(Y)
        io.set_extrapolation([order])
    options = {**AD, **({"rtol": tol, "atol": tol} if tol else {})}
    alg = cls(ios, 0.0, stop, options, h0=0.01, interval=interval, **kw)
    alg.initial_exchange()
    return alg, sa, sb, Y


def _accepted(alg):
    return [h_ns for *_, ok, h_ns in alg.steps if ok]


def test_the_adaptive_step_runs_in_the_stepping_loop_and_lands_on_every_output_point():
    alg, a, b, Y = _adaptive()
    log, seen = Log(), []
    done = stepping_loop(alg, alg.stop_ns, [log], progress=lambda d, total: seen.append((d, total)))
    assert (
        done == 2 * 10**9
        and alg.now() == 2.0
        and alg.n == len(_accepted(alg)) == len(a.times) - (len(alg.steps) - alg.n)
    )
    # the observers see the output points only, numbered as rows, at their exact times
    assert [k for k, _, _ in log.seen] == list(range(9))
    assert [t for _, t, _ in log.seen] == [k * 0.25 for k in range(9)]
    np.testing.assert_array_equal(log.seen[-1][2], [a.x, b.x])
    # a variable step, every one a whole number of nanoseconds, summing to the span
    h = _accepted(alg)
    assert sum(h) == done and len(set(h)) > 3 and max(h) > 10 * min(h)
    assert seen[-1] == (done, done) and len(seen) <= 100
    assert a.live_states == b.live_states == 0  # every saved state freed
    # Jacobi with linear extrapolation under rtol 1e-3 over a third of a period: x = cos t, v = -sin t
    np.testing.assert_allclose(log.seen[-1][2], [np.cos(2.0), -np.sin(2.0)], atol=2e-3)


def test_a_rejected_step_is_rolled_back_exactly():
    """Rejections forced at chosen attempts (a slave's step thrown off): the run equals a straight replay of
    its accepted steps bit for bit, so what each rejected step did to every slave was undone exactly."""
    glitch = (12, 20, 21, 60)  # attempts past the first steps' own rejections, two of them in a row
    alg, a, b, Y = _adaptive(a={"glitch": glitch})
    log = Log()
    stepping_loop(alg, alg.stop_ns, [log])
    assert all(not alg.steps[i][3] and alg.steps[i][2] > 100 for i in glitch)
    plain, *_ = _adaptive()
    stepping_loop(plain, plain.stop_ns, [])
    assert len(alg.steps) - alg.n == len(plain.steps) - plain.n + len(glitch)  # rejections: these added
    replay, a2, b2, _ = _adaptive(Replay, steps=_accepted(alg))
    again = Log()
    stepping_loop(replay, replay.stop_ns, [again])
    assert all(ok for *_, ok, _ in replay.steps) and _accepted(replay) == _accepted(alg)
    assert [(k, t) for k, t, _ in again.seen] == [(k, t) for k, t, _ in log.seen]
    np.testing.assert_array_equal(np.array([y for *_, y in again.seen]), np.array([y for *_, y in log.seen]))
    assert (a2.x, b2.x, a2.u, b2.u) == (a.x, b.x, a.u, b.u)


def test_a_replayed_schedule_is_taken_step_for_step():
    """Each ``step()`` returns the step it took: the schedule, the times the slaves saw and the loop's
    clock agree to the nanosecond."""
    schedule = [10_000_000] * 5 + [50_000_000, 200_000_000, 250_000_000, 250_000_000, 200_000_000]
    alg, a, b, Y = _adaptive(Replay, stop=1.0, interval=0.25, steps=schedule, tol=10.0)
    taken = [alg.step() for _ in schedule]
    assert taken == schedule and alg.t_ns == sum(schedule) == 10**9 and all(ok for *_, ok, _ in alg.steps)
    assert a.times == [sum(schedule[:i]) / 1e9 for i in range(len(schedule))]
    assert all(t0 + h == t1 for t0, h, t1 in zip(a.times, a.steps, a.times[1:]))


def test_an_adaptive_stop_or_failure_leaves_the_point_it_reached():
    alg, a, b, Y = _adaptive()
    calls = iter([False] * 7 + [True] * 100)
    done = stepping_loop(alg, alg.stop_ns, [], stop=lambda: next(calls))
    assert alg.n == 7 and done == alg.t_ns and alg.now() == done / 1e9 < 2.0
    failing, *_ = _adaptive(b={"fail_at": 0.6})
    with pytest.raises(CosimError) as info:
        stepping_loop(failing, failing.stop_ns, [])
    assert 0.6 <= info.value.time == failing.now() < 0.6 + AD["h_max"]


def test_a_nan_output_is_retried_smaller_then_named_by_the_loop():
    alg, a, b, Y = _adaptive(b={"nan_from": 0.5})
    with pytest.raises(CosimError) as info:
        stepping_loop(alg, alg.stop_ns, [], names=[("A", "y"), ("B", "y")])
    err = info.value
    assert (err.code, err.instance, err.variable) == ("non_finite_output", "B", "y")
    from_half = [s for s in alg.steps if s[0] == 0.5]  # every attempt from t = 0.5 s, the output point
    assert len(from_half) > 3 and not any(ok for *_, ok, _ in from_half[:-1]) and from_half[-1][3]
    assert from_half[-1][4] == alg.h_min_ns and err.time == alg.now() == 0.5 + 1e-9
    assert b.live_states == 0
