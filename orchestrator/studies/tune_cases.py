"""The road set of a tuning: ``[[case]]`` tables, each the base scenario under other conditions (another
road, mass, amplitude or horizon), judged with every candidate; and ``[[held_out]]`` tables, the same kind of
case judged only once, with the best candidate at the end, so that the tuning never saw them::

    [[case]]
    name = "sine 2 Hz, 30 s"        # unique among the cases and held-out cases
    stop_time = 30.0                # [s] (default: the base scenario's)
    step = 1e-3                     # [s] the co-simulation's step (default: the base's)
    run = "reference"               # judged in the monolithic reference (default) or "cosimulation"
    [case.parameters.road]          # merged per component into the base scenario's parameters
    frequency = 2.0
    [case.limits]                   # merged into the base scenario's [limits]
    rebound_stop = 0.05

The tuned component's parameters are the candidate's on top of whatever a case binds. A tuning file can
keep its cases in a file of their own (``road_set = "road-set.toml"``, whose ``[[case]]`` and
``[[held_out]]`` tables come before the tuning file's own), so that two tunings share one road set.

Every case is also run once with the controller ``variant = "passive"``: its **baseline**, against which the
score measures a candidate (``tune_score.score``) and against which the physical-limit events are counted
(an event the passive car has too is the road's, not the controller's)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from ..engine import toml_file
from ..engine.errors import ScenarioError
from ..engine.toml_file import unknown_keys
from . import cosim

#: the keys of a ``[[case]]`` or ``[[held_out]]`` table
KEYS = ("name", "stop_time", "step", "run", "parameters", "limits")
RUNS = ("reference", "cosimulation")


@dataclass(frozen=True)
class Case:
    """One condition of the road set: the base scenario with ``changes`` (``Scenario.with_merged``)."""

    name: str
    run: str = "reference"
    changes: dict = field(default_factory=dict)

    def scenario(self, base):
        """The base scenario (a ``Scenario``) under this case's conditions."""
        return base.with_merged(**self.changes) if self.changes else base


def read(data: dict, folder: Path, base_path: Path | None, problems: list) -> tuple[tuple, tuple]:
    """``(cases, held_out)`` of a tuning file's ``data`` (its ``road_set`` file's first), every problem
    appended to ``problems``; ``base_path``: the base scenario the cases are checked against (None: it has
    problems of its own)."""
    tables = {"case": [], "held_out": []}
    road_set = data.get("road_set")
    if road_set is not None:
        path = (folder / road_set).resolve() if isinstance(road_set, str) and road_set else None
        if path is None or not path.is_file():
            problems.append(f"road_set = {road_set!r}: must name a file of [[case]] and [[held_out]] tables "
                            f"(relative to {folder}){'' if path is None else f'; no such file {path}'}")  # fmt: skip
        else:
            try:
                rs = toml_file.read(path, "road set file")
            except ScenarioError as exc:
                problems += [f"road_set {path.name}: {p}" for p in exc.problems]
            else:
                problems += unknown_keys(rs, ("case", "held_out"), f"road_set {path.name}: ")
                for k in tables:
                    tables[k] += _tables(rs, k, f"road_set {path.name}: {k}", problems)
    for k in tables:
        tables[k] += _tables(data, k, k, problems)
    base = None
    if base_path is not None:
        try:  # its FMUs built first where missing or stale, as the tuning's own check of the base does
            base = cosim.load(base_path)
            cosim.load_system(base)
        except ScenarioError:  # the tuning reports the base's own problems
            base = None
    names: set = set()
    out = {
        k: tuple(c for where, t in v if (c := _case(where, t, names, base, problems)))
        for k, v in tables.items()
    }
    return out["case"], out["held_out"]


def _tables(data: dict, key: str, label: str, problems: list) -> list:
    raw = data.get(key, [])
    if not isinstance(raw, list) or not all(isinstance(t, dict) for t in raw):
        problems.append(f"{label} = {raw!r}: must be [[{key}]] tables")
        return []
    return [(f"{label}[{i}]", t) for i, t in enumerate(raw)]


def _case(where: str, table: dict, names: set, base, problems: list) -> Case | None:
    """One case of its table, or None (a problem said why); checked against the ``base`` scenario."""
    before = len(problems)
    problems += unknown_keys(table, KEYS, f"{where}.")
    name = table.get("name")
    if not isinstance(name, str) or not name.strip():
        problems.append(f"{where}.name = {name!r}: must name the case (a non-empty string)")
    elif name in names:
        problems.append(f"{where}.name = {name!r}: two cases of one name (each name once)")
    else:
        names.add(name)
    run = table.get("run", "reference")
    if run not in RUNS:
        problems.append(f"{where}.run = {run!r}: must be one of {', '.join(map(repr, RUNS))}")
    changes = {}
    for k in ("stop_time", "step"):
        if k in table:
            v = table[k]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                problems.append(f"{where}.{k} = {v!r}: must be a finite number > 0 [s]")
            else:
                changes[k] = float(v)
    for k in ("parameters", "limits"):
        if k in table:
            v = table[k]
            if not isinstance(v, dict) or (
                k == "parameters" and not all(isinstance(x, dict) for x in v.values())
            ):
                what = "[case.parameters.COMPONENT] tables" if k == "parameters" else "a table of settings"
                problems.append(f"{where}.{k} = {v!r}: must be {what}")
            else:
                changes[k] = v
    if len(problems) > before:
        return None
    case = Case(name, run, changes)
    if base is not None:  # the scenario it makes, checked as a scenario file is, against its FMUs
        try:
            cosim.load_system(case.scenario(base), build=False)
        except ScenarioError as exc:
            problems += [f"{where} ({name}): {p}" for p in exc.problems]
            return None
    return case
