"""A scenario's system loaded and checked before anything is instantiated: the SSD read, every FMU archive
checked and its model description read, the connections against the FMUs, the effective parameters (the
SSD's bindings, the scenario's overrides) typed and checked once by the domain's ``Schema``, and every name
the master and the recorder use. Every problem is listed at once (``ScenarioError``). Nothing is built here:
the caller makes the FMUs ready first."""

from __future__ import annotations

from .archive import check_archive
from .domain import GENERIC, Domain
from .errors import ScenarioError
from .scenario import Scenario
from .scenario import load as load_scenario
from .scenario_spec import _allowed_keys
from .system import read_system
from .system_check import check_against_fmus


def _parameters(scenario: Scenario, system, mds: dict, domain: Domain, problems: list) -> dict:
    """Per component: the effective parameters (the domain's schema's), each a parameter of its FMU, typed
    and checked."""
    names = [c.name for c in system.components]
    for comp in scenario.parameters:
        if comp not in names:
            problems.append(
                f"parameters.{comp}: no component {comp!r} in {system.path.name} (components: "
                f"{', '.join(names)})"
            )
    params = {}
    for c in system.components:
        model = mds[c.name].modelName
        values = domain.schema.parameters(model, c.parameters, scenario.parameters.get(c.name, {}))
        variables = {v.name: v for v in mds[c.name].modelVariables}
        for k in values:
            v = variables.get(k)
            if v is None or v.causality != "parameter":
                allowed = ", ".join(n for n, x in variables.items() if x.causality == "parameter")
                problems.append(
                    f"parameters.{c.name}.{k}: {model} has no parameter {k!r} (parameters: {allowed})"
                )
        values = {k: v for k, v in values.items() if k in variables and variables[k].causality == "parameter"}
        coerced, found = domain.schema.coerce(model, variables, values, f"parameters.{c.name}")
        problems += found
        params[c.name] = coerced
    return params


def _references(scenario: Scenario, system, mds: dict, problems: list) -> None:
    """The master's and the recorder's names: rates of components, extrapolated inputs, recorded outputs."""
    names = [c.name for c in system.components]
    for comp in scenario.rates:
        if comp not in names:
            problems.append(f"master.rates.{comp}: no component {comp!r} (components: {', '.join(names)})")
    driven = {(k.dst, k.dst_var) for k in system.connections}
    for var in scenario.extrapolate:
        if tuple(var.split(".", 1)) not in driven:
            problems.append(
                f"master.extrapolate.{var}: not a connected input (inputs: "
                f"{', '.join(sorted(f'{a}.{b}' for a, b in driven))})"
            )
    if scenario.record is None:  # the file named none and the FMUs were not there when it was loaded
        problems.append("output.variables: none named, and the system's FMUs could not be read for the "
                        "default when the scenario was loaded: load it again")  # fmt: skip
    for var in scenario.record or ():
        comp, name = var.split(".", 1)
        if comp not in mds:
            problems.append(f"output.variables: {var!r} names no component (components: {', '.join(names)})")
            continue
        v = next((x for x in mds[comp].modelVariables if x.name == name), None)
        if v is None or v.causality != "output" or v.type != "Real":
            allowed = ", ".join(x.name for x in mds[comp].modelVariables if x.causality == "output")
            problems.append(f"output.variables: {var!r} is not a Real output of {comp} (outputs: {allowed})")


def _studies(scenario: Scenario, system, mds: dict, domain: Domain, problems: list) -> None:
    """The file's study sections: each one the domain's studies read, checked by it; any other unknown."""
    allowed = ", ".join(sorted(set(_allowed_keys()[""]) | set(domain.STUDIES)))
    for name, table in scenario.studies.items():
        if name in domain.STUDIES:
            problems += domain.study_problems(name, table, system, mds)
        else:
            problems.append(f"{name}: unknown key (allowed: {allowed})")


def models(system, mds: dict) -> dict:
    """Instance -> model name."""
    return {c.name: mds[c.name].modelName for c in system.components}


def load_system(scenario: Scenario, *, domain: Domain = GENERIC):
    """Read the scenario's system and check everything against its FMUs (as they are: the caller builds
    them first). Returns ``(system, model_descriptions, parameters)`` with the effective parameters per
    component."""
    system = read_system(scenario.system)
    problems = []
    mds = {}
    for c in system.components:
        try:
            mds[c.name] = check_archive(c.source)
        except Exception as exc:
            problems.append(f"component {c.name}: {exc}")
    missing = [c for c in system.components if not c.source.is_file()]
    if missing:
        problems.append(
            f"an SSD names its FMUs relative to its own folder ({system.path.parent}): source="
            f"{missing[0].source_text!r} is {missing[0].source}. Keep the SSD beside the FMUs it names, or point "
            f"the scenario's system = at the SSD that is" + domain.system_hint()
        )
    if problems:
        raise ScenarioError(system.path, problems)
    try:
        check_against_fmus(system, mds)
        system_problems = []
    except ScenarioError as exc:  # listed with the scenario's own below, not instead of them
        system_problems = exc.problems
    params = _parameters(scenario, system, mds, domain, problems)
    problems += domain.limits(scenario.limits, models(system, mds), params)[1]
    _references(scenario, system, mds, problems)
    _studies(scenario, system, mds, domain, problems)
    if system_problems and not problems:
        raise ScenarioError(system.path, system_problems)
    if problems:
        raise ScenarioError(
            scenario.path, [f"system {system.path.name}: {p}" for p in system_problems] + problems
        )
    return system, mds, params


def check_scenario(path, *, domain: Domain = GENERIC):
    """``scenario.load`` and ``load_system`` in one, listing every problem at once: a scenario file with
    problems of its own is checked against its system's FMUs too (what of it is valid), so that ``check``
    does not list the file's problems first and the names it gets wrong only once those are fixed. The FMUs
    are read as they are (the caller builds them first)."""
    try:
        sc = load_scenario(path, domain=domain)
    except ScenarioError as exc:
        partial = getattr(exc, "partial", None)
        if partial is None or not partial.system.is_file():
            raise
        try:
            load_system(partial, domain=domain)
        except ScenarioError as more:
            prefix = "" if more.path == exc.path else f"system {partial.system.name}: "
            extra = [f"{prefix}{p}" for p in more.problems if p not in exc.problems]
            raise ScenarioError(exc.path, exc.problems + extra) from None
        except Exception:  # the file's own problems are the message; the rest waits for them
            pass
        raise
    return (sc, *load_system(sc, domain=domain))
