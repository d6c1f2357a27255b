"""A scenario file's tables read and checked, section by section, into a ``Scenario`` (``from_dict``);
``scenario.load`` reads the file. Every problem of the file is collected, then the scenario as a whole checks
itself (timing, the algorithm's compatibility rules). A table the engine does not read is a study's
(``[regress]``): kept as it is, for the domain to check (``loading.load_system``)."""

from __future__ import annotations

import math
from dataclasses import MISSING, fields
from pathlib import Path

from .errors import ScenarioError
from .scenario_spec import ADAPTIVE_KEYS, EXTRAPOLATIONS, Scenario, _allowed_keys, number
from .toml_file import read_settings, unknown_keys


def _unknown_keys(data: dict, problems: list) -> None:
    for section, allowed in _allowed_keys().items():
        table = data if section == "" else data.get(section, {})
        if not isinstance(table, dict):
            problems.append(f"[{section}] = {table!r}: must be a table")
            continue
        studies = {k for k, v in table.items() if section == "" and isinstance(v, dict)}  # a study's tables
        problems += unknown_keys(table, allowed | studies, f"{section}." if section else "")


def _identity(data: dict, path: Path, problems: list) -> dict:
    """``name``, ``description`` and the ``system`` file (resolved)."""
    name = data.get("name", path.stem)
    if not isinstance(name, str) or not name or any(c in name for c in "/\\\0"):
        problems.append(f"name = {name!r}: must be a non-empty string without path separators")
        name = path.stem
    description = data.get("description", "")
    if not isinstance(description, str):
        problems.append(f"description = {description!r}: must be a string")
        description = ""
    system = data.get("system")
    if not isinstance(system, str) or not system:
        problems.append(f"system = {system!r}: must name an SSD file (relative to {path.parent})")
        system_path = path
    else:
        system_path = (path.parent / system).resolve()
        if not system_path.is_file():
            problems.append(f"system = {system!r}: no such file {system_path}")
    return {"name": name, "description": description, "system": system_path}


def _master(master: dict, problems: list, kw: dict) -> None:
    """The master's per-input extrapolation, rates and the adaptive step's options (its numbers and choices
    are its fields' rules: ``from_dict``)."""
    ext = master.get("extrapolate", {})
    if not isinstance(ext, dict):
        problems.append(f'master.extrapolate = {ext!r}: must be a table of "component.input" = extrapolation')
    else:
        for k, v in ext.items():
            if k.count(".") != 1 or not isinstance(v, str) or v not in EXTRAPOLATIONS:
                problems.append(
                    f'master.extrapolate.{k} = {v!r}: key "component.input", value one of '
                    f"{', '.join(EXTRAPOLATIONS)}"
                )
        kw["extrapolate"] = dict(ext)
    rates = master.get("rates", {})
    if not isinstance(rates, dict):
        problems.append(
            f"master.rates = {rates!r}: must be a table of component = integer multiple of master.step"
        )
    else:
        kw["rates"] = dict(rates)  # each rate is checked with the timing (Scenario.problems)
    ad = master.get("adaptive", {})
    if not isinstance(ad, dict):
        problems.append(f"master.adaptive = {ad!r}: must be a table ({', '.join(ADAPTIVE_KEYS)})")
        return
    merged = dict(ADAPTIVE_KEYS)
    for k, v in ad.items():
        if k not in ADAPTIVE_KEYS:
            problems.append(f"master.adaptive.{k}: unknown key (allowed: {', '.join(ADAPTIVE_KEYS)})")
        else:
            val = number(problems, f"master.adaptive.{k}", v, positive=True)
            if val is not None:
                merged[k] = val
    kw["adaptive"] = merged


def _output(out: dict, problems: list, kw: dict) -> None:
    if "variables" in out:
        variables = out["variables"]
        if (
            not isinstance(variables, list)
            or not variables
            or not all(isinstance(v, str) and v.count(".") == 1 for v in variables)
        ):
            problems.append(
                f'output.variables = {variables!r}: must be a non-empty list of "component.variable"'
            )
        else:
            kw["record"] = tuple(dict.fromkeys(variables))


def _studies(data: dict) -> dict:
    """The tables the engine does not read (a study's, ``[regress]``), as they are: the domain checks them."""
    own = _allowed_keys()[""]
    return {k: v for k, v in data.items() if k not in own and isinstance(v, dict)}


def _parameters(data: dict, problems: list) -> dict:
    params = data.get("parameters", {})
    if not isinstance(params, dict):
        problems.append(f"parameters = {params!r}: must be a table of component tables")
        params = {}
    clean = {}
    for comp, values in params.items():
        if not isinstance(values, dict):
            problems.append(f"parameters.{comp} = {values!r}: must be a table of parameter = value")
            continue
        for k, v in values.items():
            if isinstance(v, (dict, list)) or v is None:
                problems.append(f"parameters.{comp}.{k} = {v!r}: must be a number, string or boolean")
            elif isinstance(v, float) and not math.isfinite(v):
                problems.append(f"parameters.{comp}.{k} = {v!r}: must be finite")
        clean[comp] = dict(values)
    return clean


def from_dict(data: dict, path: Path) -> Scenario:
    """Validate a parsed scenario table (``path`` resolves the system file and names the file in errors)."""
    path = Path(path)
    problems: list[str] = []
    _unknown_keys(data, problems)
    identity = _identity(data, path, problems)
    tables = {}
    for name in ("experiment", "master", "output"):
        t = data.get(name, {})
        tables[name] = t if isinstance(t, dict) else {}
    kw: dict = {}
    for section, table in tables.items():  # the settings with a rule of their own: declared with each field
        kw.update(read_settings(Scenario, table, problems, section=section))
    _master(tables["master"], problems, kw)
    _output(tables["output"], problems, kw)
    kw["studies"] = _studies(data)
    kw["parameters"] = _parameters(data, problems)
    limits = data.get("limits", {})
    if isinstance(limits, dict):
        kw["limits"] = dict(limits)  # the domain checks its settings (Domain.limits), the engine ``strict``
    else:
        problems.append(f"limits = {limits!r}: must be a table of settings")
    try:  # the scenario as a whole (timing, compatible options): checked by Scenario itself
        sc = Scenario(path=path, **identity, **kw)
    except ScenarioError as exc:
        problems += exc.problems
    if problems:
        error = ScenarioError(path, problems)
        error.partial = _partial(path, identity, kw)
        raise error
    return sc


def _partial(path: Path, identity: dict, kw: dict) -> Scenario:
    """What is valid of a scenario with problems, as an unchecked ``Scenario``: enough to check its names
    against the system's FMUs too (``loading.check_scenario``), so that every problem is listed at once.
    Never run: it skips ``Scenario``'s own validation."""
    kw = dict(kw)
    kw["parameters"] = {
        comp: {
            k: v
            for k, v in values.items()
            if not (
                isinstance(v, (dict, list)) or v is None or (isinstance(v, float) and not math.isfinite(v))
            )
        }
        for comp, values in kw.get("parameters", {}).items()
    }
    kw["extrapolate"] = {
        k: v for k, v in kw.get("extrapolate", {}).items() if isinstance(k, str) and k.count(".") == 1
    }
    kw.setdefault("record", ())  # none named: no name to check (the default comes of the system's FMUs)
    values = {**identity, **kw, "path": path}
    sc = object.__new__(Scenario)
    for f in fields(Scenario):
        if f.name in values:
            v = values[f.name]
        elif f.default is not MISSING:
            v = f.default
        else:
            v = f.default_factory()
        object.__setattr__(sc, f.name, v)
    return sc
