"""A plain in-process closed loop (pure plant + valve + controller, no FMI) for tests."""

from __future__ import annotations

import numpy as np
from pneucosim import controller as ctl
from pneucosim.fmus.models import plant, road, valve


def run(variant: str, t_end: float = 10.0, h: float = 1e-3, **gains):
    """Jacobi-like sampled loop with zero-order holds; returns a dict of arrays and the final state."""
    g = ctl.ControllerGains(variant=variant, **gains)
    pp, vp, r = plant.PlantParams(), valve.ValveParams(), road.Road(road.RoadParams())
    x = plant.initial_state(pp)
    zr = r(0.0)
    y = plant.outputs(0.0, x, (0.0, *zr), pp)
    meas = (y[0], y[1], y[2], y[3], y[6])
    s = ctl.init(g, meas, 0.0)
    rec = {k: [] for k in ("t", "z_s", "zddot_s", "u", "e1", "lower", "upper")}
    for k in range(round(t_end / h)):
        t = k * h
        diag = ctl.outputs(s, meas, t, g)
        u = diag[0]
        for name, v in (
            ("t", t),
            ("z_s", y[0]),
            ("zddot_s", y[5]),
            ("u", u),
            ("e1", diag[1]),
            ("lower", diag[2]),
            ("upper", diag[3]),
        ):
            rec[name].append(v)
        mdot = valve.outputs(0.0, u, x[4], vp)[0]
        zr = r(t)
        _, s = ctl.step(s, meas, t, h, g)
        x = plant.advance(t, x, h, (mdot, *zr), pp)
        y = plant.outputs(t + h, x, (mdot, *zr), pp)
        meas = (y[0], y[1], y[2], y[3], y[6])
    return {k: np.array(v) for k, v in rec.items()}, s
