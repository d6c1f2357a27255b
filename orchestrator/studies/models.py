"""What the orchestrator knows of pneucosim's own FMUs: their parameter dataclasses, so that scenario
parameters are validated before anything is loaded (the FMUs check them again at initialization), and the
outputs a scenario records when it names none."""

from __future__ import annotations

import dataclasses

from ...controller.params import ControllerGains
from ...fmus.plant import PlantParams
from ...fmus.road import RoadParams
from ...fmus.validation import ParameterError
from ...fmus.valve import ValveParams

PARAMS = {
    "PneumaticQuarterCar": PlantParams,
    "ProportionalValve": ValveParams,
    "RoadProfile": RoadParams,
    "AdaptiveFuzzyController": ControllerGains,
}

#: model -> the outputs a scenario that names no ``output.variables`` records, in this order (the paper loop's
#: components in its order give every run's ``results.csv`` columns)
RECORD = {
    "RoadProfile": ("z_r",),
    "PneumaticQuarterCar": ("z_s", "zdot_s", "z_u", "zdot_u", "P", "zddot_s", "x5", "F_t", "RSD", "RTF", "L"),
    "AdaptiveFuzzyController": (
        "u",
        "e1",
        "ppf_lower",
        "ppf_upper",
        "xhat1",
        "xhat2",
        "xhat5",
        "ghat",
        "theta2_norm",
        "theta3_norm",
        "thetaG_norm",
        "ppf_violations",
        "guard_active",
    ),
    "ProportionalValve": ("u_applied", "mdot"),
}


#: the range of an FMI 2.0 Integer (fmi2Integer is a C int)
INT32 = (-(2**31), 2**31 - 1)


def coerce(model: str, values: dict, where: str) -> tuple[dict, list[str]]:
    """Values converted to the field types of the model's dataclass, and the problems found (with ranges)."""
    cls = PARAMS.get(model)
    if cls is None:
        return dict(values), []
    fields = {f.name: f for f in dataclasses.fields(cls)}
    problems, out = [], {}
    for k, v in values.items():
        f = fields.get(k)
        if f is None:
            problems.append(f"{where}.{k}: {model} has no parameter {k!r} (parameters: {', '.join(fields)})")
            continue
        kind = type(f.default)
        if kind is float and isinstance(v, (int, float)) and not isinstance(v, bool):
            out[k] = float(v)
        elif (
            kind is int and isinstance(v, (int, float)) and not isinstance(v, bool) and float(v).is_integer()
        ):
            if not INT32[0] <= int(v) <= INT32[1]:  # an FMI Integer is 32 bits: a larger value would wrap
                problems.append(f"{where}.{k} = {v!r}: must fit an FMI Integer, {INT32[0]} to {INT32[1]}")
                continue
            out[k] = int(v)
        elif kind is str and isinstance(v, str):
            out[k] = v
        else:
            problems.append(f"{where}.{k} = {v!r}: must be {'an integer' if kind is int else kind.__name__}")
    if not problems:
        try:
            cls(**out)
        except ParameterError as exc:
            problems += [f"{where}: {p}" for p in exc.problems]
    return out, problems
