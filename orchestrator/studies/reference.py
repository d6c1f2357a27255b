"""The monolithic reference: road, plant, valve and controller as one ODE, integrated by ``solve_ivp``.

It calls the same pure functions the FMUs call (``fmus.models.plant.rhs``, ``fmus.models.valve``, ``fmus.models.road.Road``,
``controller.core.continuous``): one source of truth for every equation. Unlike the co-simulation, nothing
is held over a step: the valve sees the controller's command and the controller sees the measurement
continuously. Output has the co-simulation's names and format (``results.csv``, the same metrics), and its
metadata the same physical-limit events (``limits.py``; a strict scenario fails on them as a run does). Its
parameters come through the parameter schema from the SSD and the scenario (``closed_loop.build``): no FMU
is built or read.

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

from ...fmus.models import road  # noqa: F401 (reference.road: the road parameters, for callers)
from ..engine import recorder
from ..engine.cosimulation import strict_failure
from ..engine.runfolder import write_json
from ..engine.scenario import Scenario
from . import limits as _limits
from .closed_loop import ROLES, ClosedLoop, Stopped, build  # noqa: F401 (this module's interface)
from .cosim import RunResult, versions
from .reference_outputs import Outputs, Spill, output_blocks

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


def _integrate(loop: ClosedLoop, scenario: Scenario, tolerances: Tolerances, stop, max_steps, spill=None):
    """``(ts, Xs, error, integrator)``: the compiled DOP853 where it can, else ``solve_ivp``. ``spill``: a
    ``Spill`` for the compiled DOP853's states (they are written to its file, not kept in memory)."""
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
            buffer = spill.array(len(t_eval), len(X0)) if spill is not None else None
            release = spill.release if spill is not None else None
            return (*loop.solve_native(span, X0, t_eval, tolerances.rtol, atol, scenario.output_interval, stop,
                                       buffer, release), integrator)  # fmt: skip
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
    keep: bool | None = None,
    observe=None,
    loop=None,
) -> RunResult:
    """Integrate the scenario's closed loop; sample every output interval; write results like ``run``.

    ``loop``: the scenario's ``closed_loop.build``, where the caller made it already (to check the scenario
    before anything is written), so that its parameters are checked once.

    ``stop()`` returning True ends the solve early; so does a solve of more than ``max_steps`` DOP853 steps
    (counted in blocks of 64 by the compiled integrator, as rhs calls / 12 by ``solve_ivp``: a limit of
    work, so the same on every machine). Either way the result is incomplete and says so.

    The outputs are computed, written and handed on a block of rows at a time: ``observe(block)`` sees each
    block (``{"time": array, name: array, ...}``, in order). ``keep``: the signals in memory (the result's
    ``signals``, a dict); ``False``: not kept, ``signals`` is then a ``ResultsFile`` over ``results.csv``
    (empty without ``out_dir``); ``None`` (default): kept without ``out_dir``, and with it where they fit
    the recorder's memory limit (``recorder.MEMORY_LIMIT``), as a co-simulation's."""
    loop = loop if loop is not None else build(scenario)
    names = list(loop.record)
    limits = _limits.of(scenario.limits, loop.pp, loop.vp, loop.roles["plant"])
    counter = _limits.Counter(limits)
    rows = len(_t_eval(scenario))
    if keep is None:
        keep = out_dir is None or rows * (len(names) + 1) * 8 <= recorder.MEMORY_LIMIT
    if out_dir is not None:
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
    # signals not kept, states not either: a long solve's trajectory goes to a temporary file (the compiled
    # DOP853 writes it there) and comes back a block of rows at a time
    states = rows * len(loop.initial(scenario.start_time)) * 8
    spill = Spill(out_dir) if not keep and states > recorder.MEMORY_LIMIT else None
    outputs = Outputs(names, out_dir, keep, (counter.feed, observe), spill)
    ts, error, integrator, wall = _solve(loop, scenario, tolerances, stop, max_steps, outputs)
    signals = outputs.signals(ts)
    found = counter.events()
    strict = strict_failure(found, scenario.strict)
    if strict and error is None:
        error = strict[0]
    meta = _metadata(scenario, loop, tolerances, integrator, wall, error, strict)
    meta.update({"limits": limits.as_dict(), "events": found, "versions": versions()})
    result = RunResult(scenario, signals, meta, out_dir, error is None, error)
    if out_dir is not None:
        write_json(out_dir / "metadata.json", meta)
    return result


def _solve(loop: ClosedLoop, scenario: Scenario, tolerances: Tolerances, stop, max_steps, outputs: Outputs):
    """``(ts, error, integrator, wall time)`` of the solve (``_integrate``), its outputs fed to ``outputs`` a
    block of rows at a time; ``outputs`` closed after, whatever happens."""
    try:
        t_wall = time.perf_counter()
        ts, Xs, error, integrator = _integrate(loop, scenario, tolerances, stop, max_steps, outputs.spill)
        wall = time.perf_counter() - t_wall
        outputs.open()
        for block in output_blocks(loop, outputs.names, ts, Xs):
            outputs.feed(block)
        del Xs
    finally:
        outputs.close()
    return ts, error, integrator, wall


def _metadata(scenario: Scenario, loop: ClosedLoop, tolerances: Tolerances, integrator: str, wall: float,
              error: str | None, strict) -> dict:  # fmt: skip
    """``metadata.json``'s scenario, reference and run of a solve (its limits, events and versions apart);
    ``strict``: ``strict_failure``'s of its events."""
    return {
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
            **({"failed_on": strict[1]["event"]} if strict and error == strict[0] else {}),
        },
    }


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
    from scipy.integrate import solve_ivp  # lazy: scipy.integrate only where the compiled DOP853 is not used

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
    cols = [signals["time"]] + [signals[n] for n in names]
    with open(path, "w") as f:
        f.write(recorder.csv_header(names))
        if len(cols[0]):
            f.write(recorder.csv_rows(np.column_stack([np.asarray(c, dtype=float) for c in cols])))
