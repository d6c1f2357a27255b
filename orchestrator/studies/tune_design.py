"""The LQR's design weights as tuning parameters of ``pneucosim tune``: a candidate names the weights of
``controller/lqr.py``'s cost (``lqr_z_ref``...), and its gains ``lqr_k1..6``, the parameters the controller
FMU carries, come from the Riccati design of those weights on the nominal model. A tuned LQR is so still an
LQR, optimal for the linearised plant under some cost, and it is searched with the objective and the
optimiser every other tuning uses."""

from __future__ import annotations

import dataclasses

from ... import controller
from ...controller import lqr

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


def is_design_weight(name: str) -> bool:
    """``name`` is one of the LQR's design weights (``lqr_z_ref``...), not a parameter of the FMU."""
    return name.startswith("lqr_") and name[4:] in DESIGN_BOUNDS


def fmu_values(values: dict, bound: dict) -> dict:
    """A candidate's values as the FMU's parameters: the LQR's design weights (if any) turned into its gains
    ``lqr_k1..6`` by ``controller.lqr.design`` on the nominal model of ``bound`` (the parameters the scenario
    binds) and the candidate's other values; every other value as it is."""
    weights = {name[4:]: v for name, v in values.items() if is_design_weight(name)}
    out = {k: v for k, v in values.items() if not is_design_weight(k)}
    if weights:
        names = {f.name for f in dataclasses.fields(controller.ControllerGains)}
        nominal = controller.ControllerGains(**{k: v for k, v in {**bound, **out}.items() if k in names})
        out.update({f"lqr_k{i}": k for i, k in enumerate(lqr.design(nominal, weights), 1)})
    return out
