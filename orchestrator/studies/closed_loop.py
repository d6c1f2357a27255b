"""The paper loop as one ODE ``dX/dt = f(t, X)`` over the same pure functions the FMUs call: road, plant,
valve and controller (``build`` makes it from a scenario's system with the co-simulation's effective
parameters, read through the parameter schema from the SSD and the scenario: no FMU is built or read). The
monolithic reference (``reference.py``) and the in-process yardstick integrate it."""

from __future__ import annotations

import numpy as np

from ... import controller as ctl
from ...controller import core
from ...fmus.models import plant, road, valve
from ...fmus.numerics import native
from ...fmus.numerics.native import dop853_tableau as dop
from ..engine.errors import ScenarioError
from ..engine.scenario import Scenario
from ..engine.stop_signals import STOP, checkpoint
from . import models

ROLES = {
    "PneumaticQuarterCar": "plant",
    "ProportionalValve": "valve",
    "RoadProfile": "road",
    "AdaptiveFuzzyController": "controller",
}


class Stopped(Exception):
    """The caller's ``stop()`` ended the solve (not a signal: those raise ``Interrupted``)."""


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
        #: the outputs a run of it records, ``"component.variable"`` (``build``: the scenario's, or the paper
        #: loop's default where it names none)
        self.record: tuple = ()
        self.calls = 0
        #: ``stop()`` returning True ends a solve early (``simulate(stop=...)``)
        self.stop = None
        #: the compiled right-hand side (fmus/numerics/native, the same bits), or None for the Python one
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
    _ROAD_KINDS = {"flat": 0, "sine": 1, "bump": 2, "iso8608": 4}

    @property
    def native(self) -> bool:
        """The compiled kernels compute this loop's right-hand side."""
        return self._native is not None

    def solve_native(self, t_span, X0, t_eval, rtol: float, atol, max_step: float, stop=None, out=None,
                     release=None):  # fmt: skip
        """DOP853 in the compiled kernels (``kernels.c``: scipy's DOP853 and solve_ivp's ``t_eval`` loop over
        the compiled right-hand side): ``(ts, Xs, error)``; only where ``native``. ``stop()`` returning True
        ends it early (polled every 64 steps), with an error that says so. ``out``: the array the states are
        written into (``len(t_eval)`` rows, C order; default a new one); ``release()`` is called every
        ``RELEASE_POLLS`` polls (what a file-backed ``out`` uses to let written pages go)."""
        _, code, parr, varr, garr = self._native
        lib = native.library()
        n, t_eval = len(X0), np.ascontiguousarray(t_eval, dtype=float)
        rtol = max(float(rtol), 100 * np.finfo(float).eps)  # solve_ivp's floor on rtol, as scipy applies it
        coef = np.array(dop.A + dop.B + dop.C + dop.E3 + dop.E5 + dop.D)
        rp = self.road.p
        if rp.kind == "iso8608":
            road = np.frombuffer(self.road.iso_packed, dtype=float)  # the kernel's own ISO sums, no callback
        else:
            road = np.array(
                [rp.amplitude, rp.frequency, rp.bump_height, rp.bump_length, rp.bump_start, rp.speed]
            )

        def road_cb(t, z):
            z[0], z[1] = self.road(t)

        polls = [0]

        def poll():
            polls[0] += 1
            if release is not None and polls[0] % RELEASE_POLLS == 0:
                release()
            return 1 if STOP.signum is not None or (stop is not None and stop()) else 0

        if out is None:
            out = np.zeros((len(t_eval), n))
        elif out.shape != (len(t_eval), n) or out.dtype != np.float64 or not out.flags.c_contiguous:
            raise ValueError(f"solve_native: out must be a C-ordered float array of shape {(len(t_eval), n)}")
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
        return list(self.iter_event_counters(ts, Xs))

    def iter_event_counters(self, ts, Xs):
        """``event_counters``, one sample at a time (what a long solve streams)."""
        nv, tv, ng, tg = 0, 0.0, 0, 0.0
        for k, (t, X) in enumerate(zip(ts, Xs)):
            yield (nv, tv, ng, tg)
            if k + 1 < len(ts):
                state = ctl.ControllerState(tuple(X[6:]))
                violated, guarded = core.flags(state, self.measurement(t, X[:5]), t, self.g)
                dt = ts[k + 1] - t
                nv, tv = nv + violated, tv + violated * dt
                ng, tg = ng + guarded, tg + guarded * dt


#: ``solve_native`` calls ``release`` every this many polls (of 64 steps each)
RELEASE_POLLS = 256


def build(scenario: Scenario) -> ClosedLoop:
    """The closed loop of the scenario's system, with the effective parameters the co-simulation uses: each
    component's parameter dataclass as the schema checked it (``models.components``), no FMU built or read."""
    system, components = models.components(scenario)
    roles, p = {}, {}
    for name, (model, params) in components.items():
        role = ROLES[model]
        if role in roles:
            raise ScenarioError(
                system.path,
                [
                    f"component {name}: the reference knows only one each of {', '.join(ROLES)}; {model} is twice"
                ],
            )
        roles[role] = name
        p[role] = params
    missing = set(ROLES.values()) - set(roles)
    if missing:
        raise ScenarioError(system.path, [f"the reference needs a {', '.join(sorted(missing))} component"])
    loop = ClosedLoop(p["plant"], p["valve"], p["road"], p["controller"], roles)
    loop.record = scenario.record if scenario.record is not None else models.default_record(system)
    known = loop.outputs(scenario.start_time, loop.initial(scenario.start_time))
    unknown = [n for n in loop.record if n not in known]
    if unknown:
        raise ScenarioError(scenario.path, [f"output.variables: {n!r} is not an output of the paper loop (outputs: "
                                            f"{', '.join(known)})" for n in unknown])  # fmt: skip
    return loop
