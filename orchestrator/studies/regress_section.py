"""The scenario file's ``[regress]`` section, read by ``pneucosim regress`` (``regress.py``):

    [regress]  steps = [...] [s], horizon = 2.0 [s], thresholds = { "plant.z_s" = 1e-3, ... } (max errors)

The engine keeps a section it does not read as it is (``Scenario.studies``); pneucosim's domain checks this
one with the rest of the scenario (``cosim.PneucosimDomain``), its thresholds against the FMUs' outputs.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ..engine.errors import ScenarioError
from ..engine.scenario import Scenario
from ..engine.scenario_spec import number

NAME = "regress"
KEYS = ("horizon", "steps", "thresholds")


@dataclass(frozen=True)
class Settings:
    """What ``pneucosim regress`` measures by default. Times in s."""

    #: the communication steps compared
    steps: tuple = (4e-3, 2e-3, 1e-3, 5e-4)
    #: stop time of the comparison (None: the scenario's stop_time)
    horizon: float | None = None
    #: "component.variable" -> max abs error
    thresholds: dict = field(default_factory=dict)


def read(table) -> tuple[Settings, list[str]]:
    """The settings of a ``[regress]`` table and its problems (what is valid of it is kept)."""
    if not isinstance(table, dict):
        return Settings(), [f"[{NAME}] = {table!r}: must be a table"]
    problems = [f"{NAME}.{k}: unknown key (allowed: {', '.join(KEYS)})" for k in table if k not in KEYS]
    kw = {}
    if "steps" in table:
        steps = table["steps"]
        if not isinstance(steps, list) or len(steps) < 2:
            problems.append(f"{NAME}.steps = {steps!r}: must be a list of at least two step sizes [s]")
        else:
            vals = [number(problems, f"{NAME}.steps[]", s, positive=True) for s in steps]
            if all(v is not None for v in vals):
                kw["steps"] = tuple(vals)
    if "horizon" in table:
        v = number(problems, f"{NAME}.horizon", table["horizon"], positive=True)
        if v is not None:
            kw["horizon"] = v
    if "thresholds" in table:
        th = table["thresholds"]
        if not isinstance(th, dict):
            problems.append(
                f'{NAME}.thresholds = {th!r}: must be a table of "component.variable" = max error'
            )
        else:
            kw["thresholds"] = {
                k: v
                for k, v in th.items()
                if number(problems, f"{NAME}.thresholds.{k}", v, positive=True) is not None
            }
    return Settings(**kw), problems


def problems(table, system, mds: dict) -> list[str]:
    """Every problem of a ``[regress]`` table: its values, and thresholds on no Real output of the system's
    components (``mds``: instance -> model description)."""
    settings, found = read(table)
    names = [c.name for c in system.components]
    for var in settings.thresholds:
        comp, _, name = var.partition(".")
        v = next((x for x in mds[comp].modelVariables if x.name == name), None) if comp in mds else None
        if v is None or v.causality != "output" or v.type != "Real":
            found.append(
                f"{NAME}.thresholds.{var}: not a Real output of a component (components: {', '.join(names)})"
            )
    return found


def settings(scenario: Scenario) -> Settings:
    """The scenario's ``[regress]`` settings; ``ScenarioError`` naming its file where the section is wrong."""
    out, found = read(scenario.studies.get(NAME, {}))
    if found:
        raise ScenarioError(scenario.path, found)
    return out
