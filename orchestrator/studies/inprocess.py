"""The paper loop stepped in-process with the pure models and no FMI at all, in exactly the master's Jacobi
order: the yardstick for the FMI overhead (``benchmarks/bench_master.py``) and a check that the FMU wrappers
add nothing (it reproduces ``pneucosim run`` bit for bit, a test)."""

from __future__ import annotations

import numpy as np

from ... import controller as ctl
from ...fmus.models import plant, valve
from ..engine.scenario import Scenario
from .closed_loop import build


def run(scenario: Scenario) -> dict:
    """Jacobi with zero-order hold at ``scenario.step``; returns ``z_s``, ``u``, ``P`` and ``mdot`` at every step."""
    loop = build(scenario)  # the effective parameters, exactly as the FMUs get them
    pp, vp, g, r = loop.pp, loop.vp, loop.g, loop.road
    h_ns, t0_ns, n = round(scenario.step * 1e9), round(scenario.start_time * 1e9), scenario.n_steps
    time = lambda k: (t0_ns + k * h_ns) / 1e9
    t = time(0)
    x = plant.initial_state(pp)
    v = 0.0
    # the master's initial exchange, in signal-flow order: road, plant, controller, valve
    zr = r(t)
    mdot = 0.0
    meas = loop.measurement(t, x)
    s = ctl.init(g, meas, t)
    u = ctl.outputs(s, meas, t, g)[0]
    mdot = valve.outputs(v, u, x[4], vp)[0]
    zs, us, Ps, mdots = [x[0]], [u], [x[4]], [mdot]
    for k in range(n):
        t, t1 = time(k), time(k + 1)
        dt = t1 - t
        x_new = plant.advance(t, x, dt, (mdot, *zr), pp)
        s = ctl.advance(s, meas, t, dt, g)
        v = valve.advance_spool(v, u, dt, vp)
        # outputs at t_{k+1} with the inputs held over the step (what the FMUs report after doStep)
        u = ctl.outputs(s, meas, t1, g)[0]
        mdot_out = valve.outputs(v, us[-1], Ps[-1], vp)[0]
        # every output the plant FMU reports, as it does: with the inputs held over the step
        pout = plant.outputs(t1, x_new, (mdot, *zr), pp)
        x = x_new
        zr = r(t1)
        meas = (pout[0], pout[1], pout[2], pout[3], pout[6])  # z_s, zdot_s, z_u, zdot_u, x5
        mdot = mdot_out
        zs.append(x[0])
        us.append(u)
        Ps.append(x[4])
        mdots.append(mdot)
    return {
        "time": np.array([time(k) for k in range(n + 1)]),
        "plant.z_s": np.array(zs),
        "controller.u": np.array(us),
        "plant.P": np.array(Ps),
        "valve.mdot": np.array(mdots),
    }
