"""The workflows of ``pneucosim``'s command line, as functions: ``load``, ``run`` and ``reference`` here,
``compare`` and ``regress`` in ``comparisons``, ``build`` in ``building``. Each ``pneucosim`` sub-command is
a thin layer over one of them (``orchestrator/cli/commands.py``); what a function writes into ``out`` is what
the command writes.

A scenario is a TOML file (docs/coupling.md lists its keys) or a ``Scenario`` that ``load`` returned.
Changes come as keyword arguments named like the ``Scenario``'s fields (``stop_time=2.0``, ``step=5e-4``,
``extrapolation="zoh"``); ``parameters={"controller": {"k1": 30.0}}`` is merged per component into the
file's ``[parameters]``. Every changed scenario is validated as a file is: a bad value raises
``ScenarioError`` listing every problem.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

from .orchestrator.engine.errors import ScenarioError
from .orchestrator.engine.runfolder import RunFolder
from .orchestrator.engine.scenario import Scenario
from .results import Result


def load(scenario, **changes) -> Scenario:
    """Read and validate a scenario file, with ``changes`` applied.

    Parameters
    ----------
    scenario : str, os.PathLike or Scenario
        A scenario TOML file (``scenarios/paper-sine.toml``), or a ``Scenario`` to change.
    **changes
        ``Scenario`` fields to change: ``stop_time``, ``step``, ``output_interval``, ``algorithm``,
        ``extrapolation``, ``record``, ...; ``parameters`` is merged per component, ``limits`` (the
        physical limits' settings, ``{"strict": True}`` among them) into the file's ``[limits]``.

    Returns
    -------
    Scenario
        Frozen and valid. ``dataclasses.replace(sc, ...)`` and ``sc.with_changes(...)`` give changed copies,
        validated again.

    Raises
    ------
    ScenarioError
        The file cannot be read, or the scenario has problems (every one is listed); an unknown change.
    """
    from .orchestrator.studies import cosim  # lazy: the studies load only when a function runs

    sc = scenario if isinstance(scenario, Scenario) else cosim.load(scenario)
    if not changes:
        return sc
    fields = {f.name for f in dataclasses.fields(Scenario)} - {"path"}
    unknown = sorted(set(changes) - fields)
    if unknown:
        raise ScenarioError(
            sc.path, [f"{k!r}: not a scenario field (allowed: {', '.join(sorted(fields))})" for k in unknown]
        )
    return sc.with_merged(**changes)


def run(
    scenario, *, out=None, overwrite: bool = False, progress=None, report: bool = True, **changes
) -> Result:
    """Co-simulate a scenario with its FMUs (built first where they are missing or stale).

    Parameters
    ----------
    scenario : str, os.PathLike or Scenario
        The scenario file or a loaded ``Scenario``.
    out : str or os.PathLike, optional
        A run folder to write (new or empty; see ``overwrite``): ``results.csv``, ``metrics.json``,
        ``metadata.json`` and, with ``report``, ``report.md`` and its figures. Without it nothing is written.
    overwrite : bool
        Clear ``out`` first (only a folder that pneucosim wrote).
    progress : callable, optional
        ``progress(n, total)`` every few hundred steps.
    report : bool
        Write ``report.md`` and its figures into ``out`` (half a second for matplotlib).
    **changes
        Scenario changes, as for ``load``.

    Returns
    -------
    Result
        Signals, metrics and metadata. A run that failed or was stopped comes back with
        ``complete = False`` and ``error`` set, and its folder says so; it does not raise. Without ``out``
        the signals are arrays in memory, every one of them however long the run. With ``out`` they are in
        memory only where they are small (under 4 MiB: about 18 s of the default signals at 1 ms); a
        longer run's ``signals`` read each column from ``results.csv`` when asked, and the metrics, figures
        and report are computed a block of rows at a time, so memory stays flat in the run's length. For
        long runs pass ``out`` and read back only what you need: ``read_run(out, signals=[...])``.

    Examples
    --------
    >>> import pneucosim
    >>> r = pneucosim.run("scenarios/paper-sine.toml", stop_time=2.0)
    >>> r.metrics["rms_acceleration"]  # [m/s²]
    """
    from .orchestrator.studies import cosim  # lazy: the studies load only when a function runs

    sc = load(scenario, **changes)
    if out is None:
        run_ = cosim.simulate(sc, progress=progress)
        return Result(run_.signals, metrics_of(run_), run_.metadata, None, sc)
    cosim.load_system(sc)  # every problem of the system and its FMUs before the folder is touched
    out = Path(out)
    with RunFolder(out, "run", overwrite=overwrite):
        run_ = cosim.simulate(sc, out_dir=out, progress=progress)
        return _written(run_, out, report)


def reference(
    scenario,
    *,
    out=None,
    overwrite: bool = False,
    method: str = "DOP853",
    rtol: float = 1e-10,
    integrator: str = "native",
    report: bool = True,
    **changes,
) -> Result:
    """Solve the scenario's closed loop as one ODE: the same equations as the FMUs, no coupling.

    Parameters
    ----------
    scenario, out, overwrite, report, **changes
        As for ``run``.
    method : {"DOP853", "RK45", "LSODA", "Radau", "BDF"}
        The integration method (other than DOP853 needs ``integrator="scipy"``).
    rtol : float
        Relative tolerance, in (0, 1).
    integrator : {"native", "scipy"}
        DOP853 in the compiled kernels (where they load), or scipy's ``solve_ivp``.

    Returns
    -------
    Result
        As ``run``'s; ``metadata["reference"]`` names the integrator that ran and its right-hand side calls.
    """
    from .orchestrator.studies import closed_loop  # lazy: the studies load only when a function runs
    from .orchestrator.studies import reference as ref  # lazy: as above

    sc = load(scenario, **changes)
    loop = closed_loop.build(sc)  # every problem before the folder is touched; no FMU is built or read
    tol = tolerances(method, rtol, integrator)
    if out is None:
        run_ = ref.simulate(sc, tolerances=tol, loop=loop)
        return Result(run_.signals, metrics_of(run_), run_.metadata, None, sc)
    out = Path(out)
    with RunFolder(out, "reference", overwrite=overwrite):
        run_ = ref.simulate(sc, tolerances=tol, out_dir=out, loop=loop)
        return _written(run_, out, report)


def tolerances(method: str, rtol: float, integrator: str):
    """The reference's solver settings, checked: ``ScenarioError`` naming the bad one."""
    from .orchestrator.studies import reference as ref  # lazy: the studies load only when a function runs

    problems = []
    if method not in ref.METHODS:
        problems.append(f"method {method!r}: allowed {', '.join(ref.METHODS)}")
    if integrator not in ("native", "scipy"):
        problems.append(f"integrator {integrator!r}: allowed native, scipy")
    if not (isinstance(rtol, (int, float)) and 0 < rtol < 1):
        problems.append(f"rtol {rtol!r}: must be a relative tolerance in (0, 1)")
    if problems:
        raise ScenarioError("reference", problems)
    return ref.Tolerances(method=method, rtol=rtol, integrator=integrator)


def metrics_of(run_) -> dict:
    """A run's ``metrics.json``: ``studies.metrics.compute`` of its signals, its completion and events."""
    from .orchestrator.studies import metrics  # lazy: the studies load only when a function runs

    m = metrics.compute(run_.signals, limits=run_.metadata.get("limits"))
    # a metric the run is too short for (``..._after_2s`` of a 1 s run) is NaN: None in JSON, strict JSON
    m = {k: None if isinstance(v, float) and not math.isfinite(v) else v for k, v in m.items()}
    m["complete"] = run_.complete
    m["events"] = run_.metadata.get("events", [])
    return m


def _written(run_, out: Path, report: bool) -> Result:
    from .orchestrator.studies import report as reports  # lazy: the studies load only when a function runs

    m = metrics_of(run_)
    (out / "metrics.json").write_text(json.dumps(m, indent=2, sort_keys=True, allow_nan=False) + "\n")
    if report:
        reports.run_report(run_, m, out)
    return Result(run_.signals, m, run_.metadata, out, run_.scenario)
