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

from .. import controller as ctl
from ..controller import core
from ..fmus import native, plant, road, valve
from .cosim import RunResult, load_system, versions
from .errors import ScenarioError
from .runfolder import STOP, checkpoint, write_json
from .scenario import Scenario

ROLES = {
    "PneumaticQuarterCar": "plant",
    "ProportionalValve": "valve",
    "RoadProfile": "road",
    "AdaptiveFuzzyController": "controller",
}


class Stopped(Exception):
    """The caller's ``stop()`` ended the solve (not a signal: those raise ``Interrupted``)."""


@dataclass(frozen=True)
class Tolerances:
    method: str = "DOP853"
    rtol: float = 1e-10
    atol_scale: float = 1.0  #: multiplies every absolute tolerance
    #: "native": DOP853 in the compiled kernels where they load, else scipy; "scipy": ``solve_ivp`` always
    integrator: str = "native"


class ClosedLoop:
    """The paper loop as ``dX/dt = f(t, X)``, ``X = [plant (5) | spool (1) | controller ODE]``."""

    def __init__(
        self,
        pp: plant.PlantParams,
        vp: valve.ValveParams,
        rp: road.RoadParams,
        g: ctl.ControllerGains,
        roles: dict,
    ):
        self.pp, self.vp, self.g = pp, vp, g
        self.road = road.Road(rp)
        self.roles = roles  #: role -> component name
        self.calls = 0
        #: ``stop()`` returning True ends a solve early (``simulate(stop=...)``)
        self.stop = None
        #: the compiled right-hand side (fmus/native, the same bits), or None for the Python one
        self._native = None
        k = core.kernel(g)
        if k is not None:
            lib, code, garr, _ = k
            parrays = (native.params_array(pp, "plant"), native.params_array(vp, "valve"), garr)
            self._native = (lib.pnc_loop_rhs, code, *parrays)

    def measurement(self, t, xp):
        """The controller's measurement ``y``: the plant's outputs through ``controller.measurement``."""
        if self.g.x5_source == "pressure":  # the plant's x5 is not needed (nor computed)
            return core.measurement((xp[0], xp[1], xp[2], xp[3], 0.0, xp[4]), self.g)
        m_s = plant.sprung_mass(t, self.pp)
        return (xp[0], xp[1], xp[2], xp[3], (xp[4] - self.pp.P_atm) * self.pp.A_as / m_s)

    def rhs(self, t, X):
        self.calls += 1
        checkpoint()  # a signal ends the solve here (solve_ivp has no other hook)
        if self.stop is not None and self.stop():
            raise Stopped(f"reference stopped by its caller at t = {t:.9g} s")
        if self._native is not None:
            f, code, parr, varr, garr = self._native
            X = np.ascontiguousarray(X, dtype=float)
            dX = np.empty_like(X)
            z_r, zdot_r = self.road(t)
            if f(code, parr, varr, garr, t, X.ctypes.data, z_r, zdot_r, dX.ctypes.data) == 0:
                return dX
        return self.python_rhs(t, X)

    #: the road profiles the native integrator evaluates itself (others are called back in Python)
    _ROAD_KINDS = {"flat": 0, "sine": 1, "bump": 2}

    @property
    def native(self) -> bool:
        """The compiled kernels compute this loop's right-hand side."""
        return self._native is not None

    def solve_native(self, t_span, X0, t_eval, rtol: float, atol, max_step: float, stop=None):
        """DOP853 in the compiled kernels (``kernels.c``: scipy's DOP853 and solve_ivp's ``t_eval`` loop over
        the compiled right-hand side): ``(ts, Xs, error)``; only where ``native``. ``stop()`` returning True
        ends it early (polled every 64 steps), with an error that says so."""
        from ..fmus.native import dop853_tableau as dop

        _, code, parr, varr, garr = self._native
        lib = native.library()
        n, t_eval = len(X0), np.ascontiguousarray(t_eval, dtype=float)
        rtol = max(float(rtol), 100 * np.finfo(float).eps)  # solve_ivp's floor on rtol, as scipy applies it
        coef = np.array(dop.A + dop.B + dop.C + dop.E3 + dop.E5 + dop.D)
        rp = self.road.p
        road = np.array([rp.amplitude, rp.frequency, rp.bump_height, rp.bump_length, rp.bump_start, rp.speed])

        def road_cb(t, z):
            z[0], z[1] = self.road(t)

        def poll():
            return 1 if STOP.signum is not None or (stop is not None and stop()) else 0

        out = np.zeros((len(t_eval), n))
        info, fail_x = np.zeros(4), np.zeros(n)
        X0, atol = np.ascontiguousarray(X0, dtype=float), np.ascontiguousarray(atol, dtype=float)
        keep = (native.ROAD_CALLBACK(road_cb), native.POLL_CALLBACK(poll))  # alive for the call
        status = lib.pnc_reference_dop853(
            code, parr, varr, garr, self._ROAD_KINDS.get(rp.kind, 3), road.ctypes.data, keep[0],
            coef.ctypes.data, n, float(t_span[0]), float(t_span[1]), X0.ctypes.data, float(rtol),
            atol.ctypes.data, float(max_step), len(t_eval), t_eval.ctypes.data, out.ctypes.data,
            info.ctypes.data, fail_x.ctypes.data, keep[1],
        )  # fmt: skip
        self.calls += int(info[0])
        rows = int(info[2])
        ts, Xs = t_eval[:rows], out[:rows]
        if status == 1:  # the right-hand side failed: the Python one raises with the full message
            self.python_rhs(info[3], fail_x)
            raise RuntimeError(f"the kernel's right-hand side failed at t = {info[3]!r}, Python's did not")
        if status == 3:
            checkpoint()  # a signal raises; else the caller's stop asked
            t_end = float(ts[-1]) if rows else float(t_span[0])
            return ts, Xs, f"reference stopped by its caller after t = {t_end:.9g} s"
        if status == 2:
            return ts, Xs, "DOP853 stopped: Required step size is less than spacing between numbers."
        return ts, Xs, None

    def python_rhs(self, t, X):
        """``rhs`` in the Python modules (the specification; also where the kernel reports a failure)."""
        xp = X[:5]
        v = X[5]
        xc = X[6:]
        z_r, zdot_r = self.road(t)
        y = self.measurement(t, xp)
        u, dxc = core.continuous(xc, y, t, self.g)
        mdot, dv = self._valve(u, v, xp[4])
        dxp = plant.rhs(t, xp, (mdot, z_r, zdot_r), self.pp)
        return [*dxp, dv, *dxc]

    def _valve(self, u, v, P):
        if self.vp.tau == 0.0:
            return valve.outputs(0.0, u, P, self.vp)[0], 0.0
        return valve.mass_flow(v, P, self.vp), valve.spool_rhs(v, u, self.vp)

    def initial(self, t0):
        xp = plant.initial_state(self.pp)
        y = self.measurement(t0, xp)
        xc = list(ctl.init(self.g, y, t0).x)
        return [*xp, 0.0, *xc]

    def atol(self, n, scale):
        return np.array([1e-12, 1e-11, 1e-12, 1e-11, 1e-4, 1e-10] + [1e-10] * (n - 6)) * scale

    def outputs(self, t, X, counters=(0, 0.0, 0, 0.0)) -> dict:
        """Every recordable output at one instant, named like the co-simulation's; ``counters`` are the
        controller's event counters up to ``t`` (``event_counters``)."""
        xp, v, xc = X[:5], X[5], X[6:]
        z_r, zdot_r = self.road(t)
        y = self.measurement(t, xp)
        state = ctl.ControllerState(tuple(xc), *counters)
        diag = ctl.outputs(state, y, t, self.g)
        u = diag[0]
        vout = valve.outputs(v, u, xp[4], self.vp)
        pout = plant.outputs(t, xp, (vout[0], z_r, zdot_r), self.pp)
        r = self.roles
        out = {f"{r['road']}.z_r": z_r, f"{r['road']}.zdot_r": zdot_r}
        out.update({f"{r['plant']}.{n}": val for n, val in zip(plant.OUTPUTS, pout)})
        out.update({f"{r['valve']}.{n}": val for n, val in zip(valve.OUTPUTS, vout)})
        out.update({f"{r['controller']}.{n}": val for n, val in zip(ctl.DIAGNOSTICS, diag)})
        return out

    def event_counters(self, ts, Xs) -> list[tuple]:
        """The controller's event counters at each sample, as the co-simulation counts them per sub-step:
        the PPF bound broken and the theta_G guard active are evaluated at each sample, and a sample that
        starts flagged counts once, with the time to the next sample (so at ``t_k`` the counters cover
        ``[t_0, t_k)``). Counts are of samples here, of RK4 sub-steps in co-simulation: compare the times."""
        out, nv, tv, ng, tg = [], 0, 0.0, 0, 0.0
        for k, (t, X) in enumerate(zip(ts, Xs)):
            out.append((nv, tv, ng, tg))
            if k + 1 < len(ts):
                state = ctl.ControllerState(tuple(X[6:]))
                violated, guarded = core.flags(state, self.measurement(t, X[:5]), t, self.g)
                dt = ts[k + 1] - t
                nv, tv = nv + violated, tv + violated * dt
                ng, tg = ng + guarded, tg + guarded * dt
        return out


def build(scenario: Scenario) -> ClosedLoop:
    """The closed loop of the scenario's system, with the effective parameters the co-simulation uses."""
    system, mds, params = load_system(scenario)
    roles, p = {}, {}
    for c in system.components:
        role = ROLES.get(mds[c.name].modelName)
        if role is None or role in roles:
            raise ScenarioError(
                system.path,
                [
                    f"component {c.name}: the reference knows only one each of "
                    f"{', '.join(ROLES)}; {mds[c.name].modelName} is not supported"
                ],
            )
        roles[role] = c.name
        p[role] = params[c.name]
    missing = set(ROLES.values()) - set(roles)
    if missing:
        raise ScenarioError(system.path, [f"the reference needs a {', '.join(sorted(missing))} component"])
    return ClosedLoop(
        plant.PlantParams(**p["plant"]),
        valve.ValveParams(**p["valve"]),
        road.RoadParams(**p["road"]),
        ctl.ControllerGains(**p["controller"]),
        roles,
    )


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
    every = round(scenario.output_interval / scenario.step)
    n_out = scenario.n_steps // every
    t_eval = scenario.start_time + np.arange(n_out + 1) * scenario.output_interval
    t_eval[-1] = min(t_eval[-1], scenario.stop_time)
    X0 = loop.initial(scenario.start_time)
    t_wall = time.perf_counter()
    error = None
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
            ts, Xs, error = loop.solve_native(
                (scenario.start_time, scenario.stop_time),
                X0,
                t_eval,
                tolerances.rtol,
                loop.atol(len(X0), tolerances.atol_scale),
                scenario.output_interval,
                stop,
            )
        else:
            ts, Xs, error = _solve_ivp(loop, scenario, X0, t_eval, tolerances)
    except ArithmeticError as exc:  # StateError: the physics left its domain
        error = f"reference stopped: {exc}"
        ts, Xs = np.zeros(0), np.zeros((0, len(X0)))
    except Stopped as exc:
        error = str(exc)
        ts, Xs = np.zeros(0), np.zeros((0, len(X0)))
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
    from .recorder import csv_header, csv_rows

    cols = [signals["time"]] + [signals[n] for n in names]
    with open(path, "w") as f:
        f.write(csv_header(names))
        if len(cols[0]):
            f.write(csv_rows(np.column_stack([np.asarray(c, dtype=float) for c in cols])))
