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
from scipy.integrate import solve_ivp

from .. import controller as ctl
from ..controller import core
from ..fmus import native, plant, road, valve
from .cosim import RunResult, load_system, versions
from .errors import ScenarioError
from .runfolder import checkpoint, write_json
from .scenario import Scenario

ROLES = {
    "PneumaticQuarterCar": "plant",
    "ProportionalValve": "valve",
    "RoadProfile": "road",
    "AdaptiveFuzzyController": "controller",
}


@dataclass(frozen=True)
class Tolerances:
    method: str = "DOP853"
    rtol: float = 1e-10
    atol_scale: float = 1.0  #: multiplies every absolute tolerance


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
        #: the compiled right-hand side (fmus/native, the same bits), or None for the Python one
        self._native = None
        k = core.kernel(g)
        if k is not None:
            lib, code, garr, _ = k
            parrays = (native.params_array(pp, "plant"), native.params_array(vp, "valve"), garr)
            self._native = (lib.pnc_loop_rhs, code, *parrays)

    def measurement(self, t, xp):
        m_s = plant.sprung_mass(t, self.pp)
        return (xp[0], xp[1], xp[2], xp[3], (xp[4] - self.pp.P_atm) * self.pp.A_as / m_s)

    def rhs(self, t, X):
        self.calls += 1
        checkpoint()  # a signal ends the solve here (solve_ivp has no other hook)
        if self._native is not None:
            f, code, parr, varr, garr = self._native
            X = np.ascontiguousarray(X, dtype=float)
            dX = np.empty_like(X)
            z_r, zdot_r = self.road(t)
            if f(code, parr, varr, garr, t, X.ctypes.data, z_r, zdot_r, dX.ctypes.data) == 0:
                return dX
        return self.python_rhs(t, X)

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

    def outputs(self, t, X) -> dict:
        """Every recordable output at one instant, named like the co-simulation's."""
        xp, v, xc = X[:5], X[5], X[6:]
        z_r, zdot_r = self.road(t)
        y = self.measurement(t, xp)
        state = ctl.ControllerState(tuple(xc))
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
    scenario: Scenario, *, tolerances: Tolerances = Tolerances(), out_dir: Path | None = None
) -> RunResult:
    """Integrate the scenario's closed loop; sample every output interval; write results like ``run``."""
    loop = build(scenario)
    every = round(scenario.output_interval / scenario.step)
    n_out = scenario.n_steps // every
    t_eval = scenario.start_time + np.arange(n_out + 1) * scenario.output_interval
    t_eval[-1] = min(t_eval[-1], scenario.stop_time)
    X0 = loop.initial(scenario.start_time)
    t_wall = time.perf_counter()
    error = None
    try:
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
        ts, Xs = sol.t, sol.y.T
        if sol.status != 0:
            error = f"solve_ivp stopped: {sol.message}"
    except ArithmeticError as exc:  # StateError: the physics left its domain
        error = f"reference stopped: {exc}"
        ts, Xs = np.zeros(0), np.zeros((0, len(X0)))
    wall = time.perf_counter() - t_wall
    rows = [loop.outputs(t, X) for t, X in zip(ts, Xs)]
    signals = {"time": np.asarray(ts)}
    for name in scenario.record:
        signals[name] = np.array([r[name] for r in rows]) if rows else np.zeros(0)
    meta = {
        "scenario": {"name": scenario.name, "file": str(scenario.path)},
        "reference": {
            "method": tolerances.method,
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


def write_csv(path: Path, signals: dict, names) -> None:
    """A results CSV like the recorder's (``repr`` numbers, quoted header)."""
    cols = [signals["time"]] + [signals[n] for n in names]
    with open(path, "w") as f:
        f.write(",".join(['"time"'] + [f'"{n}"' for n in names]) + "\n")
        for row in zip(*cols):
            f.write(",".join(repr(float(v)) for v in row) + "\n")
