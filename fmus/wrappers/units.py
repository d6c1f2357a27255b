"""The units of the FMUs' variables, for ``modelDescription.xml``: every Real carries a ``unit`` and the model
description lists each unit once in ``UnitDefinitions`` with its SI base-unit exponents, so that a tool shows
and checks units (FMI 2.0, section 2.2.2). A variable's unit is the one in brackets at the end of its
description (``"body velocity [m/s]"``); ``[-]`` is dimensionless, unit ``"1"``.
"""

from __future__ import annotations

import math
import re
from xml.etree.ElementTree import Element, SubElement

#: unit -> (SI base-unit exponents, factor): the value in SI base units is ``factor * value``
UNITS = {
    "1": ({}, 1.0),
    "m": ({"m": 1}, 1.0),
    "m^2": ({"m": 2}, 1.0),
    "m/s": ({"m": 1, "s": -1}, 1.0),
    "m/s^2": ({"m": 1, "s": -2}, 1.0),
    "m/s^3": ({"m": 1, "s": -3}, 1.0),
    "s": ({"s": 1}, 1.0),
    "1/s": ({"s": -1}, 1.0),
    "1/s^2": ({"s": -2}, 1.0),
    "1/s^3": ({"s": -3}, 1.0),
    "Hz": ({"s": -1}, 1.0),
    "rad/s": ({"rad": 1, "s": -1}, 1.0),
    "cycle/m": ({"rad": 1, "m": -1}, 2.0 * math.pi),
    "kg": ({"kg": 1}, 1.0),
    "kg/s": ({"kg": 1, "s": -1}, 1.0),
    "K": ({"K": 1}, 1.0),
    "N": ({"kg": 1, "m": 1, "s": -2}, 1.0),
    "N/m": ({"kg": 1, "s": -2}, 1.0),
    "N s/m": ({"kg": 1, "s": -1}, 1.0),
    "Pa": ({"kg": 1, "m": -1, "s": -2}, 1.0),
    "J/(kg K)": ({"m": 2, "s": -2, "K": -1}, 1.0),
    "V": ({"kg": 1, "m": 2, "s": -3, "A": -1}, 1.0),
    "kg/(s V)": ({"m": -2, "s": 2, "A": 1}, 1.0),
    "V/m": ({"kg": 1, "m": 1, "s": -3, "A": -1}, 1.0),
    "V s/m": ({"kg": 1, "m": 1, "s": -2, "A": -1}, 1.0),
    "V s^2/m": ({"kg": 1, "m": 1, "s": -1, "A": -1}, 1.0),
    "V/(m s)": ({"kg": 1, "m": 1, "s": -4, "A": -1}, 1.0),
    "m/(s^3 V)": ({"kg": -1, "m": -1, "A": 1}, 1.0),
}

_BRACKETS = re.compile(r"\[([^\]]*)\]\s*$")


class UnitError(ValueError):
    """A Real's description names no unit, or one that ``UNITS`` does not define."""


def unit_of(name: str, description: str) -> str:
    """The unit of a Real from its description; ``UnitError`` where there is none or it is unknown."""
    found = _BRACKETS.search(description or "")
    if not found:
        raise UnitError(f"{name}: its description {description!r} ends with no [unit]")
    unit = "1" if found.group(1) == "-" else found.group(1)
    if unit not in UNITS:
        raise UnitError(f"{name}: unit [{unit}] is not in fmus/wrappers/units.py UNITS")
    return unit


def add_to(root) -> None:
    """Give every Real of the model description ``root`` its ``unit`` and add the ``UnitDefinitions``."""
    used = []
    for v in root.iter("ScalarVariable"):
        real = v.find("Real")
        if real is not None:
            unit = unit_of(v.get("name"), v.get("description", ""))
            real.set("unit", unit)
            if unit not in used:
                used.append(unit)
    defs = Element("UnitDefinitions")
    for unit in sorted(used):
        exponents, factor = UNITS[unit]
        base = SubElement(
            SubElement(defs, "Unit", name=unit), "BaseUnit", {k: str(e) for k, e in exponents.items()}
        )
        if factor != 1.0:
            base.set("factor", repr(factor))
    # FMI 2.0 order: CoSimulation, UnitDefinitions, TypeDefinitions, LogCategories, DefaultExperiment, ...
    children = list(root)
    at = next(i for i, c in enumerate(children) if c.tag == "CoSimulation") + 1
    root.insert(at, defs)
