"""One source for the layout of both kinds of FMU: ``fmus/numerics/native/layout.h``, generated from the Python classes.

The parameter dataclasses (their fields, defaults and ``RULES``) and the FMU classes (their inputs and
outputs) fix, for the C code:

- the parameter structs the kernels read (``Plant``, ``Valve``, ``Road``, ``Gains``): the numeric fields in
  dataclass order, then the derived values ``EXTRAS`` names; ``native.params_array`` packs the same order;
- the variant codes (``controller.params.VARIANTS``);
- each FMU's variable table, in value-reference order (the pythonfmu FMUs register their variables in the
  same order: parameters, inputs, outputs), with start values, causalities and validation rules.

A field renamed, added or reordered changes the header; ``tests/wrappers/test_native_fmus.py`` regenerates it and
fails where the committed one differs. Regenerate with ``python -m pneucosim.fmus.wrappers.layout``.
"""

from __future__ import annotations

import dataclasses
import importlib
from dataclasses import dataclass
from pathlib import Path

from ... import controller
from ..models import plant, road, valve

HEADER = Path(__file__).resolve().parents[1] / "numerics" / "native" / "layout.h"


@dataclass(frozen=True)
class Component:
    """One parameter dataclass as C sees it."""

    #: the C struct name
    struct: str
    params: type
    #: derived values appended to the struct, in order (properties of the dataclass)
    extras: tuple[str, ...] = ()

    def numeric_fields(self) -> list[str]:
        return [f.name for f in dataclasses.fields(self.params) if not isinstance(f.default, str)]

    def values(self, p) -> list[float]:
        """``p`` packed as the struct: numeric fields, then the extras."""
        return [float(getattr(p, name)) for name in self.numeric_fields() + list(self.extras)]


COMPONENTS = {
    "plant": Component("Plant", plant.PlantParams),
    "valve": Component("Valve", valve.ValveParams),
    "road": Component("Road", road.RoadParams),
    "gains": Component("Gains", controller.ControllerGains, ("g3_nominal", "ppf_offset", "x5_from_pressure")),
}

#: FMU model name -> (component key, wrapper module, class name)
MODELS = {
    "PneumaticQuarterCar": ("plant", "pneumatic_quarter_car_fmu"),
    "ProportionalValve": ("valve", "proportional_valve_fmu"),
    "RoadProfile": ("road", "road_profile_fmu"),
    "AdaptiveFuzzyController": ("gains", "adaptive_fuzzy_controller_fmu"),
}

_RULE_KINDS = {None: "PNC_RULE_NONE", "finite": "PNC_RULE_FINITE", "pos": "PNC_RULE_POS"}
_RULE_KINDS.update({"nonneg": "PNC_RULE_NONNEG", "range": "PNC_RULE_RANGE", "open": "PNC_RULE_OPEN"})
_RULE_KINDS["choice"] = "PNC_RULE_CHOICE"


def wrapper_class(model: str) -> type:
    """The pythonfmu class of ``model`` (imports pythonfmu)."""
    module = importlib.import_module(f"{__package__}.{MODELS[model][1]}")
    return getattr(module, model)


def variables(model: str) -> list[dict]:
    """The FMU's variables in value-reference order: name, type, causality, start, description, rule."""
    comp = COMPONENTS[MODELS[model][0]]
    cls = wrapper_class(model)
    out, numeric = [], comp.numeric_fields()
    for f in dataclasses.fields(comp.params):
        kind = {float: "real", int: "integer", str: "string"}[type(f.default)]
        slot = numeric.index(f.name) if f.name in numeric else -1
        rule = comp.params.RULES.get(f.name)
        out.append(dict(name=f.name, type=kind, causality="parameter", start=f.default, slot=slot, rule=rule))
    for i, (name, (start, _)) in enumerate(cls.INPUTS.items()):
        out.append(dict(name=name, type="real", causality="input", start=start, slot=i, rule=None))
    for i, name in enumerate(cls.OUTPUTS):
        out.append(dict(name=name, type="real", causality="output", start=0.0, slot=i, rule=None))
    return out


def _c_double(x: float) -> str:
    return repr(float(x)) if float(x) == float(x) else "NAN"


def _c_string(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _struct(comp: Component) -> list[str]:
    names = comp.numeric_fields()
    source = comp.params.__module__.split(".", 1)[1].replace(".", "/") + ".py"  # pneucosim.fmus.models.plant
    lines = [f"typedef struct {{ /* {source} {comp.params.__name__}: numeric fields in order"]
    lines[0] += f", then {', '.join(comp.extras)} */" if comp.extras else " */"
    for i in range(0, len(names), 10):
        lines.append(f"    double {', '.join(names[i : i + 10])};")
    if comp.extras:
        lines.append(f"    double {', '.join(comp.extras)};")
    lines.append(f"}} {comp.struct};")
    return lines


def _table(model: str) -> list[str]:
    vs = variables(model)
    lines, choices = [], []
    for v in vs:
        if v["rule"] and v["rule"][0] == "choice":
            items = ", ".join(_c_string(c) for c in v["rule"][1])
            choices.append(f"static const char *const PNC_CHOICES_{model}_{v['name']}[] = {{{items}, NULL}};")
    lines += choices
    owner = COMPONENTS[MODELS[model][0]].params.__name__
    lines.append(f"static const char PNC_OWNER_{model}[] = {_c_string(owner)};")
    lines.append(f"static const PncVariable PNC_VARIABLES_{model}[] = {{")
    for vr, v in enumerate(vs):
        rule = v["rule"] or (None,)
        lo = hi = "0.0"
        choice = "NULL"
        if rule[0] in ("range", "open"):
            lo, hi = _c_double(rule[1]), _c_double(rule[2])
        if rule[0] == "choice":
            choice = f"PNC_CHOICES_{model}_{v['name']}"
        start = "0.0" if v["type"] == "string" else _c_double(v["start"])
        start_s = _c_string(v["start"]) if v["type"] == "string" else "NULL"
        lines.append(
            f"    {{{_c_string(v['name'])}, PNC_{v['type'].upper()}, PNC_{v['causality'].upper()}, {start}, "
            f"{start_s}, {v['slot']}, {_RULE_KINDS[rule[0]]}, {lo}, {hi}, {choice}}}, /* vr {vr} */"
        )
    lines.append("};")
    n_in = sum(v["causality"] == "input" for v in vs)
    n_out = sum(v["causality"] == "output" for v in vs)
    first_in = next(i for i, v in enumerate(vs) if v["causality"] == "input") if n_in else len(vs)
    first_out = next(i for i, v in enumerate(vs) if v["causality"] == "output")
    lines.append(
        f"enum {{ PNC_N_VARIABLES_{model} = {len(vs)}, PNC_N_INPUTS_{model} = {n_in}, "
        f"PNC_FIRST_INPUT_{model} = {first_in}, PNC_N_OUTPUTS_{model} = {n_out}, "
        f"PNC_FIRST_OUTPUT_{model} = {first_out} }};"
    )
    return lines


def render() -> str:
    """The text of ``layout.h``."""
    out = [
        "/* GENERATED by `python -m pneucosim.fmus.wrappers.layout` (fmus/wrappers/layout.py) from the parameter dataclasses and",
        " * the FMU classes: do not edit. tests/wrappers/test_native_fmus.py fails where it is not current. */",
        "#ifndef PNEUCOSIM_LAYOUT_H",
        "#define PNEUCOSIM_LAYOUT_H",
        "",
    ]
    for comp in COMPONENTS.values():
        out += _struct(comp) + [""]
    codes = ", ".join(f"{v.upper()} = {i}" for i, v in enumerate(controller.params.VARIANTS))
    out += [f"enum {{ {codes} }}; /* controller/params.py VARIANTS */", "", "#endif", ""]
    out += [
        "/* ---- the FMI layer's variable tables (fmus/wrappers/fmu.c defines PNC_FMU_TABLES) ---- */",
        "#if defined(PNC_FMU_TABLES) && !defined(PNEUCOSIM_LAYOUT_TABLES)",
        "#define PNEUCOSIM_LAYOUT_TABLES",
        "typedef enum { PNC_REAL, PNC_INTEGER, PNC_STRING } PncType;",
        "typedef enum { PNC_PARAMETER, PNC_INPUT, PNC_OUTPUT } PncCausality;",
        "typedef enum {",
        "    PNC_RULE_NONE, PNC_RULE_FINITE, PNC_RULE_POS, PNC_RULE_NONNEG, PNC_RULE_RANGE, PNC_RULE_OPEN,",
        "    PNC_RULE_CHOICE",
        "} PncRuleKind;",
        "typedef struct {",
        "    const char *name;",
        "    PncType type;",
        "    PncCausality causality;",
        "    double start;             /* Real and Integer */",
        "    const char *start_string; /* String */",
        "    int slot;                 /* parameter: index in the struct (-1: a string); input, output: index */",
        "    PncRuleKind rule;",
        "    double lo, hi;",
        "    const char *const *choices;",
        "} PncVariable;",
        "",
    ]
    for model in MODELS:
        out += _table(model) + [""]
    out += ["#endif", ""]
    return "\n".join(out)


def write(path: Path = HEADER) -> Path:
    path.write_text(render())
    return path


if __name__ == "__main__":
    print(write())
