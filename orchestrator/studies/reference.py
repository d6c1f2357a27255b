"""The monolithic reference: road, plant, valve and controller as one ODE, integrated by ``solve_ivp``.

It calls the same pure functions the FMUs call (``fmus.plant.rhs``, ``fmus.valve``, ``fmus.road.Road``,
``controller.core.continuous``): one source of truth for every equation. Unlike the co-simulation, nothing
is held over a step: the valve sees the controller's command and the controller sees the measurement
continuously. Output has the co-simulation's names and format (``results.csv``, the same metrics).

Default solver: ``DOP853`` (explicit 8th order) with ``rtol = 1e-10`` and absolute tolerances scaled per
state (1e-12 m, 1e-11 m/s, 1e-4 Pa, 1e-10 for controller states), ``max_step`` = the output interval. The
loop is not stiff in the ODE sense (fastest linear mode: the 300 rad/s command filters), but the erf
saturation of a command thousands of volts beyond ``u_L`` switches like a relay, which an error-controlled
explicit method resolves with very short steps; ``Radau`` is available as the stiff cross-check.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...fmus import road  # noqa: F401 (reference.road: the road parameters, for callers)
from ..engine.runfolder import write_json
from ..engine.scenario import Scenario
from .closed_loop import ROLES, ClosedLoop, Stopped, build  # noqa: F401 (this module's interface)
from .cosim import RunResult, versions

#: the integration methods (DOP853 is also the compiled kernels'; the others are scipy's ``solve_ivp``)
METHODS = ("DOP853", "RK45", "LSODA", "Radau", "BDF")


@dataclass(frozen=True)
class Tolerances:
    method: str = "DOP853"
    rtol: float = 1e-10
    atol_scale: float = 1.0  #: multiplies every absolute tolerance
    #: "native": DOP853 in the compiled kernels where they load, else scipy; "scipy": ``solve_ivp`` always
    integrator: str = "native"


def _t_eval(scenario: Scenario) -> np.ndarray:
    every = round(scenario.output_interval / scenario.step)
    t_eval = scenario.start_time + np.arange(scenario.n_steps // every + 1) * scenario.output_interval
    t_eval[-1] = min(t_eval[-1], scenario.stop_time)
    return t_eval


def _integrate(loop: ClosedLoop, scenario: Scenario, tolerances: Tolerances, stop, max_steps):
    """``(ts, Xs, error, integrator)``: the compiled DOP853 where it can, else ``solve_ivp``."""
    X0, t_eval = loop.initial(scenario.start_time), _t_eval(scenario)
    native_solve = (
        tolerances.method == "DOP853"
        and tolerances.integrator == "native"
        and loop.native
        and len(X0) <= 64  # the kernel's state limit
        and scenario.stop_time > scenario.start_time
    )
    integrator = "pneucosim kernels" if native_solve else "scipy solve_ivp"
    stop = loop.stop = _with_step_limit(stop, max_steps, loop, native_solve)
    try:
        if native_solve:
            span, atol = (scenario.start_time, scenario.stop_time), loop.atol(len(X0), tolerances.atol_scale)
            return (*loop.solve_native(span, X0, t_eval, tolerances.rtol, atol, scenario.output_interval, stop),
                    integrator)  # fmt: skip
        return (*_solve_ivp(loop, scenario, X0, t_eval, tolerances), integrator)
    except ArithmeticError as exc:  # StateError: the physics left its domain
        error = f"reference stopped: {exc}"
    except Stopped as exc:
        error = str(exc)
    return np.zeros(0), np.zeros((0, len(X0))), error, integrator


def simulate(
    scenario: Scenario,
    *,
    tolerances: Tolerances = Tolerances(),
    out_dir: Path | None = None,
    stop=None,
    max_steps: int | None = None,
) -> RunResult:
    """Integrate the scenario's closed loop; sample every output interval; write results like ``run``.

    ``stop()`` returning True ends the solve early; so does a solve of more than ``max_steps`` DOP853 steps
    (counted in blocks of 64 by the compiled integrator, as rhs calls / 12 by ``solve_ivp``: a limit of
    work, so the same on every machine). Either way the result is incomplete and says so."""
    loop = build(scenario)
    t_wall = time.perf_counter()
    ts, Xs, error, integrator = _integrate(loop, scenario, tolerances, stop, max_steps)
    wall = time.perf_counter() - t_wall
    rows = [loop.outputs(t, X, c) for t, X, c in zip(ts, Xs, loop.event_counters(ts, Xs))]
    signals = {"time": np.asarray(ts)}
    for name in scenario.record:
        signals[name] = np.array([r[name] for r in rows]) if rows else np.zeros(0)
    meta = {
        "scenario": {"name": scenario.name, "file": str(scenario.path)},
        "reference": {
            "method": tolerances.method,
            "integrator": integrator,
            "rhs": "native" if loop.native else "python",
            "rtol": tolerances.rtol,
            "atol_scale": tolerances.atol_scale,
            "rhs_calls": loop.calls,
            "wall_time": wall,
        },
        "run": {
            "command": "reference",
            "complete": error is None,
            "status": "complete" if error is None else "failed",
            "error": error,
            "wall_time": wall,
        },
        "versions": versions(),
    }
    result = RunResult(scenario, signals, meta, out_dir, error is None, error)
    if out_dir is not None:
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        write_csv(out_dir / "results.csv", signals, scenario.record)
        write_json(out_dir / "metadata.json", meta)
    return result


def _with_step_limit(stop, max_steps: int | None, loop: ClosedLoop, native_solve: bool):
    """``stop`` and, where ``max_steps`` is given, a count of the integrator's steps beyond it."""
    if max_steps is None:
        return stop
    polls = [0]

    def too_many() -> bool:
        if native_solve:  # polled every 64 steps
            polls[0] += 1
            over = polls[0] * 64 > max_steps
        else:
            over = loop.calls > 12 * max_steps
        return over or (stop is not None and stop())

    return too_many


def _solve_ivp(loop: ClosedLoop, scenario: Scenario, X0, t_eval, tolerances: Tolerances):
    """scipy's ``solve_ivp`` over ``loop.rhs``: ``(ts, Xs, error)``."""
    from scipy.integrate import solve_ivp

    sol = solve_ivp(
        loop.rhs,
        (scenario.start_time, scenario.stop_time),
        X0,
        method=tolerances.method,
        t_eval=t_eval,
        rtol=tolerances.rtol,
        atol=loop.atol(len(X0), tolerances.atol_scale),
        max_step=scenario.output_interval,
    )
    return sol.t, sol.y.T, (f"solve_ivp stopped: {sol.message}" if sol.status != 0 else None)


def write_csv(path: Path, signals: dict, names) -> None:
    """A results CSV like the recorder's (the same writer)."""
    from ..engine.recorder import csv_header, csv_rows

    cols = [signals["time"]] + [signals[n] for n in names]
    with open(path, "w") as f:
        f.write(csv_header(names))
        if len(cols[0]):
            f.write(csv_rows(np.column_stack([np.asarray(c, dtype=float) for c in cols])))
