"""Tuning parameters that are not the controller FMU's own, turned into its parameters (``fmu_values``).

- The LQR's design weights: a candidate names the weights of ``controller/lqr.py``'s cost (``lqr_z_ref``...),
  and its gains ``lqr_k1..6``, the parameters the controller FMU carries, come from the Riccati design of
  those weights on the nominal model. A tuned LQR is so still an LQR, optimal for the linearised plant under
  some cost, and it is searched with the objective and the optimiser every other tuning uses.
- Ratios that hold the controller's own conditions by construction (``RATIOS``): ``lambda_inf_ratio`` gives
  ``lambda_inf = ratio * lambda_0`` and ``a3_ratio`` gives ``a3 = ratio * a1 * a2``, each ratio below 1, so that
  no candidate breaks ``lambda_inf < lambda_0`` or ``a1*a2 > a3`` (the controller refuses those: 54 of the
  192 candidates of the first road-set search were lost so, docs/tuning.md).
- Where a search starts (``start_values``, ``start_point``): every parameter a tuning can name, the ratios and
  design weights included, as the base scenario runs it."""

from __future__ import annotations

import dataclasses
import math

from ... import controller
from ...controller import lqr
from . import cosim

#: the LQR's design weights (``controller/lqr.py``'s Bryson scales, ``a_ref = 1`` fixed: only their ratios
#: matter), tuned as ``lqr_<weight>``: a candidate's weights become its gains ``lqr_k1..6`` by the Riccati
#: design on the nominal model, so that a tuned LQR is still an LQR (stable for the linearised plant)
DESIGN_BOUNDS = {
    "z_ref": (1e-4, 1.0, True),
    "zdot_ref": (1e-3, 10.0, True),
    "zu_ref": (1e-4, 1.0, True),
    "i_ref": (1e-2, 1e3, True),
    "v_ref": (0.1, 1000.0, True),
}


#: ratio parameter -> (the FMU parameter it sets, the parameters whose product it multiplies)
RATIOS = {"lambda_inf_ratio": ("lambda_inf", ("lambda_0",)), "a3_ratio": ("a3", ("a1", "a2"))}
#: where each ratio is searched unless the tuning file says, on a log scale, below 1: from about the least
#: ratio the default boxes of its parameters allow (1e-3/10, 1/(300*3000)); the shipped tuning's ratios are
#: 0.28 and 2.5e-4
RATIO_BOUNDS = {"lambda_inf_ratio": (1e-4, 0.99, True), "a3_ratio": (1e-6, 0.99, True)}


def ratio_values(values: dict) -> dict:
    """The ratios of ``values`` (parameter name -> value, a number or its text as a model description's
    start value, with every parameter of each ratio): ``lambda_inf / lambda_0`` and ``a3 / (a1 * a2)``."""
    return {name: float(values[target]) / math.prod(float(values[f]) for f in factors)
            for name, (target, factors) in RATIOS.items()}  # fmt: skip


def is_design_weight(name: str) -> bool:
    """``name`` is one of the LQR's design weights (``lqr_z_ref``...), not a parameter of the FMU."""
    return name.startswith("lqr_") and name[4:] in DESIGN_BOUNDS


def fmu_values(values: dict, bound: dict) -> dict:
    """A candidate's values as the FMU's parameters: the LQR's design weights (if any) turned into its gains
    ``lqr_k1..6`` by ``controller.lqr.design`` on the nominal model of ``bound`` (the parameters the scenario
    binds) and the candidate's other values; each ratio of ``RATIOS`` turned into its parameter, from the
    candidate's factors, else those ``bound`` gives, else the controller's defaults; every other value as
    it is."""
    weights = {name[4:]: v for name, v in values.items() if is_design_weight(name)}
    out = {k: v for k, v in values.items() if not is_design_weight(k) and k not in RATIOS}
    defaults = {f.name: f.default for f in dataclasses.fields(controller.ControllerGains)}
    for name, (target, factors) in RATIOS.items():
        if name in values:
            out[target] = values[name] * math.prod(out.get(f, bound.get(f, defaults[f])) for f in factors)
    if weights:
        names = {f.name for f in dataclasses.fields(controller.ControllerGains)}
        nominal = controller.ControllerGains(**{k: v for k, v in {**bound, **out}.items() if k in names})
        out.update({f"lqr_k{i}": k for i, k in enumerate(lqr.design(nominal, weights), 1)})
    return out


def start_values(t) -> dict:
    """Every parameter that a tuning ``t`` (a ``tune.Tuning``) of its component can name, as its base
    scenario runs it: the FMU's defaults, the LQR's design weights, what the scenario binds, the ratios."""
    _, mds, params = cosim.load_system(cosim.load(t.base))
    values = {v.name: v.start for v in mds[t.component].modelVariables if v.causality == "parameter"}
    values.update({f"lqr_{k}": v for k, v in lqr.WEIGHTS.items()})  # the LQR's design weights
    values.update(params.get(t.component, {}))  # the defaults, with what the scenario binds
    values.update(ratio_values(values))  # lambda_inf_ratio, a3_ratio as the base has them
    return values


def start_point(t, base_values: dict) -> list[float]:
    """The base scenario's values of the tuned parameters as a point of the unit cube (clipped)."""
    x = []
    for prm in t.params:
        v = min(max(float(base_values[prm.name] if prm.start is None else prm.start), prm.low), prm.high)
        u = (
            (math.log(v / prm.low) / math.log(prm.high / prm.low))
            if prm.log
            else (v - prm.low) / (prm.high - prm.low)
        )
        x.append(min(max(u, 0.0), 1.0))
    return x
