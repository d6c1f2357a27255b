"""What the orchestrator knows of pneucosim's own FMUs: their parameter schema (``SCHEMA``: each model's
parameter dataclass, which validates a scenario's values once, before anything is loaded; the FMU's own
initialisation is the component's), and the outputs a scenario records when it names none. ``components``
reads a scenario's parameters through the schema from its SSD alone, no FMU built or read (the monolithic
reference)."""

from __future__ import annotations

import dataclasses

from ...controller.params import ControllerGains
from ...fmus.models.plant import PlantParams
from ...fmus.models.road import RoadParams
from ...fmus.models.valve import ValveParams
from ...fmus.numerics.validation import ParameterError
from ..engine import archive, domain
from ..engine.errors import ScenarioError
from ..engine.system import read_system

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


def check(model: str, values: dict, where: str) -> tuple[object | None, dict, list[str]]:
    """``(parameters, values, problems)``: ``values`` converted to the field types of the model's dataclass
    and the dataclass made of them (it validates them, the one check on the way to the FMU), or None with
    every problem found (with ranges)."""
    cls = PARAMS[model]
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
    if problems:
        return None, out, problems
    try:
        return cls(**out), out, []
    except ParameterError as exc:
        return None, out, [f"{where}: {p}" for p in exc.problems]


class PneucosimSchema(domain.Schema):
    """pneucosim's four models typed and validated by their parameter dataclasses; any other model as the
    engine's schema checks it (its model description's types)."""

    def coerce(self, model, variables, values, where):
        if model in PARAMS:
            return check(model, values, where)[1:]
        return super().coerce(model, variables, values, where)


SCHEMA = PneucosimSchema()


def model_of(component) -> str:
    """The model of a component of pneucosim's, its FMU not built nor loaded: pneucosim's builders name each
    FMU after its model (``fmus/build/AdaptiveFuzzyController.fmu``, ``.../native/...``); an FMU named
    otherwise (a study's copy, ``plant.fmu``) is asked its model description's ``modelName``, where it is."""
    if component.source.stem in PARAMS or not component.source.is_file():
        return component.source.stem
    return archive.check_archive(component.source).modelName


def components(scenario) -> tuple:
    """``(system, {instance: (model, parameters)})`` of the scenario's system, every component one of
    pneucosim's models with its effective parameters (the SSD's bindings, then the scenario's overrides)
    as its dataclass, checked once by ``SCHEMA``; from the SSD and the scenario alone (no FMU is built or
    read). ``ScenarioError`` lists every problem: a component of another model, a parameter that is not
    one, a value out of range."""
    system = read_system(scenario.system)
    names = [c.name for c in system.components]
    problems = [f"parameters.{comp}: no component {comp!r} in {system.path.name} (components: {', '.join(names)})"
                for comp in scenario.parameters if comp not in names]  # fmt: skip
    out = {}
    for c in system.components:
        try:
            model = model_of(c)
        except Exception as exc:  # an archive refused: its message says why
            problems.append(f"component {c.name}: {exc}")
            continue
        if model not in PARAMS:
            problems.append(
                f"component {c.name}: {c.source.name} is none of pneucosim's models ({', '.join(PARAMS)})"
            )
            continue
        values = SCHEMA.parameters(model, c.parameters, scenario.parameters.get(c.name, {}))
        params, _, found = check(model, values, f"parameters.{c.name}")
        problems += found
        out[c.name] = (model, params)
    if problems:
        raise ScenarioError(scenario.path, problems)
    return system, out


def default_record(system) -> tuple[str, ...]:
    """What a scenario of pneucosim's models that names no ``output.variables`` records (``RECORD`` per
    component, in the system's order: the default ``cosim.load`` reads from the FMUs)."""
    return tuple(f"{c.name}.{name}" for c in system.components for name in RECORD.get(model_of(c), ()))


def variant_scenario(sc, variant: str, controller: str = "controller"):
    """``sc`` with the controller component ``controller`` switched to ``variant`` (its name says which)."""
    params = {k: dict(v) for k, v in sc.parameters.items()}
    params.setdefault(controller, {})["variant"] = variant
    return sc.with_changes(parameters=params, name=f"{sc.name}-{variant}")
