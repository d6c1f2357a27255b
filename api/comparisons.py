"""The studies that return tables: ``compare`` (every controller variant against passive) and ``regress``
(co-simulation error against step size). Scenarios and changes as in ``workflows.load``."""

from __future__ import annotations

import json
import os
from pathlib import Path

from .orchestrator.engine.errors import ScenarioError
from .orchestrator.engine.runfolder import RunFolder
from .results import Table
from .workflows import load


def compare(
    scenario,
    variants=None,
    *,
    tuned=None,
    reference: bool = True,
    out=None,
    overwrite: bool = False,
    progress=None,
    **changes,
) -> Table:
    """Run each controller variant on one scenario (and its monolithic reference); one row per variant.

    Parameters
    ----------
    scenario, out, overwrite, **changes
        As for ``run``; ``out`` receives ``comparison.md``, ``comparison.json``, the figures and each
        variant's run folder under ``runs/``.
    variants : list of str, optional
        Default: passive, backstepping, back_cfc, back_ppf, proposed, lqr.
    tuned : str, os.PathLike or a list of them, optional
        One more row per file: the controller with that scenario file's parameters, ``"tuned"`` where its
        variant is the proposed one, ``"<variant>_tuned"`` otherwise (``"lqr_tuned"``).
    reference : bool
        Also solve each variant's monolithic reference (its ``reference_rms_acceleration`` column).
    progress : callable, optional
        ``progress(variant)`` after each row.

    Returns
    -------
    Table
        Rows of ``variant`` and its metrics (units as in ``metrics.json``); ``table.data`` is the whole
        comparison, signals included.
    """
    from .orchestrator.studies import compare as study  # lazy: the studies load only when one runs
    from .orchestrator.studies import cosim  # lazy: as above

    sc = load(scenario, **changes)
    variants = _checked_variants(list(variants) if variants is not None else list(study.VARIANTS))
    cosim.load_system(sc)
    tuned = [] if tuned is None else [tuned] if isinstance(tuned, (str, os.PathLike)) else list(tuned)
    for path in tuned:
        load(path)  # a scenario file, checked before any work
    kwargs = dict(with_reference=reference, progress=progress, tuned=tuned)
    if out is None:
        data = study.compare(sc, variants, **kwargs)
    else:
        out = Path(out)
        with RunFolder(out, "compare", overwrite=overwrite):
            data = study.compare(sc, variants, out_dir=out / "runs", **kwargs)
            study.write(data, out)
    return Table(_variant_rows(data), title=f"{sc.name}: controller variants", data=data, folder=out)


def _checked_variants(variants: list[str]) -> list[str]:
    """``variants``, each a controller variant: ``ScenarioError`` naming every unknown one otherwise."""
    from . import controller  # lazy: the controller package loads only when a comparison runs

    bad = [v for v in variants if v not in controller.VARIANTS]
    if bad:
        raise ScenarioError(
            "variants", [f"{v!r}: unknown variant (allowed: {', '.join(controller.VARIANTS)})" for v in bad]
        )
    return variants


def _variant_rows(data: dict) -> list[dict]:
    """One row per variant of a comparison: its scalar metrics and its reference's RMS acceleration."""
    rows = []
    for v, m in data["variants"].items():
        row = {"variant": v, **{k: x for k, x in m.items() if not isinstance(x, (dict, list))}}
        if v in data["reference"]:
            row["reference_rms_acceleration"] = data["reference"][v].get("rms_acceleration")
        rows.append(row)
    return rows


def regress(
    scenario,
    steps=None,
    horizon: float | None = None,
    *,
    methods: bool = False,
    out=None,
    overwrite: bool = False,
    progress=None,
    **changes,
) -> Table:
    """The co-simulation's error against the monolithic reference, step by step.

    Parameters
    ----------
    scenario, out, overwrite, **changes
        As for ``run``; ``out`` receives ``regress.json``, ``regress.md`` and the convergence plot.
    steps : list of float, optional
        Communication steps [s], at least two, each dividing the largest (default: the scenario's
        ``[regress] steps``).
    horizon : float, optional
        Simulated time [s] (default: the scenario's ``[regress] horizon``, else its run).
    methods : bool
        Also compare fixed-step ZOH, linear extrapolation and the adaptive step (``table.data["methods"]``).
    progress : callable, optional
        ``progress(step)`` after each step.

    Returns
    -------
    Table
        One row per step: ``step`` [s], ``wall_time`` [s] and, per variable, its max and RMS error (in its
        unit) and the observed order; ``table.data`` is the whole study.
    """
    from .orchestrator.studies import cosim  # lazy: the studies load only when one runs
    from .orchestrator.studies import regress as study  # lazy: as above

    sc = load(scenario, **changes)
    settings = study.settings(sc)
    steps = check_steps(steps if steps is not None else settings.steps, "steps")
    horizon = horizon if horizon is not None else (settings.horizon or sc.stop_time)
    _check_grid(sc, steps, horizon)
    sc = sc.with_changes(stop_time=sc.start_time + horizon)
    cosim.load_system(sc)

    def measure() -> dict:
        data = study.regress(sc, steps, progress=progress)
        if methods:
            data["methods"] = study.methods(sc, steps)
        return data

    if out is None:
        data = measure()
    else:
        out = Path(out)
        with RunFolder(out, "regress", overwrite=overwrite):
            data = measure()
            study.write(data, out)
            if methods:
                _write_methods(data["methods"], out, study.methods_table(data["methods"]))
    return Table(_error_rows(data), title=f"{sc.name}: error vs step", data=data, folder=out)


def _write_methods(methods: dict, out: Path, table: str) -> None:
    """The coupling methods' comparison: ``methods.json``, and ``table`` appended to ``regress.md``."""
    (out / "methods.json").write_text(json.dumps(methods, indent=2) + "\n")
    with open(out / "regress.md", "a") as f:
        f.write("\n## Coupling methods: error vs wall time\n\n")
        f.write(table + "\n")


def _check_grid(sc, steps: list[float], horizon) -> None:
    """Every step divides the largest, and the horizon is a whole number of it: ``ScenarioError`` otherwise."""
    largest = max(steps)
    if not (isinstance(horizon, (int, float)) and 0 < horizon < float("inf")):
        raise ScenarioError("horizon", [f"{horizon!r}: must be a positive number of seconds"])
    problems = [f"step {h:g} does not divide the largest step {largest:g}" for h in steps
                if abs(largest / h - round(largest / h)) > 1e-9]  # fmt: skip
    if abs(horizon / largest - round(horizon / largest)) > 1e-9:
        problems.append(f"horizon {horizon:g} s is not a whole number of the largest step {largest:g} s")
    if problems:
        raise ScenarioError(sc.path, problems)


def _error_rows(data: dict) -> list[dict]:
    """One row per step of a regress study: step, wall time, completion, and per variable max, RMS, order."""
    rows = []
    for r in data["rows"]:
        row = {"step": r["step"], "wall_time": r["wall_time"], "complete": r["complete"]}
        for v in data["variables"]:
            row |= {f"{v} max": r[v]["max"], f"{v} rms": r[v]["rms"], f"{v} order": r[v].get("order")}
        rows.append(row)
    return rows


def check_steps(steps, argument: str) -> list[float]:
    """At least two positive, finite step sizes [s]: ``ScenarioError`` naming ``argument`` otherwise."""
    try:
        out = [float(s) for s in steps]
    except (TypeError, ValueError):
        out = []
    if len(out) < 2 or any(not (0 < s < float("inf")) for s in out):
        raise ScenarioError(
            argument, [f"{steps!r}: expected at least two positive, finite step sizes, e.g. 4e-3,2e-3,1e-3"]
        )
    return out
