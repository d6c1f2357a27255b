"""The workflows of ``pneucosim``'s command line, as functions: ``load``, ``run``, ``reference``,
``compare``, ``regress``, ``build``. Each ``pneucosim`` sub-command is a thin layer over one of them
(``orchestrator/commands.py``); what a function writes into ``out`` is what the command writes.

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
from .orchestrator.engine.runfolder import RunFolder, check_writable
from .orchestrator.engine.scenario import Scenario
from .results import Result, Table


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
    from .orchestrator.studies import cosim

    sc = scenario if isinstance(scenario, Scenario) else cosim.load(scenario)
    if not changes:
        return sc
    fields = {f.name for f in dataclasses.fields(Scenario)} - {"path"}
    unknown = sorted(set(changes) - fields)
    if unknown:
        raise ScenarioError(
            sc.path, [f"{k!r}: not a scenario field (allowed: {', '.join(sorted(fields))})" for k in unknown]
        )
    if "parameters" in changes:
        merged = {c: dict(v) for c, v in sc.parameters.items()}
        for component, values in changes["parameters"].items():
            if not isinstance(values, dict):
                raise ScenarioError(sc.path, [f"parameters[{component!r}] = {values!r}: must be a dict"])
            merged.setdefault(component, {}).update(values)
        changes = {**changes, "parameters": merged}
    if isinstance(changes.get("limits"), dict):
        changes = {**changes, "limits": {**sc.limits, **changes["limits"]}}
    return sc.with_changes(**changes)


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
    from .orchestrator.studies import cosim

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
    from .orchestrator.studies import cosim
    from .orchestrator.studies import reference as ref

    sc = load(scenario, **changes)
    cosim.load_system(sc)
    tol = tolerances(method, rtol, integrator)
    if out is None:
        run_ = ref.simulate(sc, tolerances=tol)
        return Result(run_.signals, metrics_of(run_), run_.metadata, None, sc)
    out = Path(out)
    with RunFolder(out, "reference", overwrite=overwrite):
        run_ = ref.simulate(sc, tolerances=tol, out_dir=out)
        return _written(run_, out, report)


def tolerances(method: str, rtol: float, integrator: str):
    """The reference's solver settings, checked: ``ScenarioError`` naming the bad one."""
    from .orchestrator.studies import reference as ref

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
    from .orchestrator.studies import metrics

    m = metrics.compute(run_.signals, limits=run_.metadata.get("limits"))
    # a metric the run is too short for (``..._after_2s`` of a 1 s run) is NaN: None in JSON, strict JSON
    m = {k: None if isinstance(v, float) and not math.isfinite(v) else v for k, v in m.items()}
    m["complete"] = run_.complete
    m["events"] = run_.metadata.get("events", [])
    return m


def _written(run_, out: Path, report: bool) -> Result:
    from .orchestrator.studies import report as reports

    m = metrics_of(run_)
    (out / "metrics.json").write_text(json.dumps(m, indent=2, sort_keys=True, allow_nan=False) + "\n")
    if report:
        reports.run_report(run_, m, out)
    return Result(run_.signals, m, run_.metadata, out, run_.scenario)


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
    tuned : str or os.PathLike, optional
        One more row, ``"tuned"``: the controller with this scenario file's parameters.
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
    from . import controller
    from .orchestrator.studies import compare as study
    from .orchestrator.studies import cosim

    sc = load(scenario, **changes)
    variants = list(variants) if variants is not None else list(study.VARIANTS)
    bad = [v for v in variants if v not in controller.VARIANTS]
    if bad:
        raise ScenarioError(
            "variants", [f"{v!r}: unknown variant (allowed: {', '.join(controller.VARIANTS)})" for v in bad]
        )
    cosim.load_system(sc)
    if tuned is not None:
        load(tuned)  # a scenario file, checked before any work
    kwargs = dict(with_reference=reference, progress=progress, tuned=tuned)
    if out is None:
        data = study.compare(sc, variants, **kwargs)
    else:
        out = Path(out)
        with RunFolder(out, "compare", overwrite=overwrite):
            data = study.compare(sc, variants, out_dir=out / "runs", **kwargs)
            study.write(data, out)
    rows = []
    for v, m in data["variants"].items():
        row = {"variant": v, **{k: x for k, x in m.items() if not isinstance(x, (dict, list))}}
        if v in data["reference"]:
            row["reference_rms_acceleration"] = data["reference"][v].get("rms_acceleration")
        rows.append(row)
    return Table(rows, title=f"{sc.name}: controller variants", data=data, folder=out)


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
    from .orchestrator.studies import cosim
    from .orchestrator.studies import regress as study

    sc = load(scenario, **changes)
    settings = study.settings(sc)
    steps = check_steps(steps if steps is not None else settings.steps, "steps")
    horizon = horizon if horizon is not None else (settings.horizon or sc.stop_time)
    largest = max(steps)
    if not (isinstance(horizon, (int, float)) and 0 < horizon < float("inf")):
        raise ScenarioError("horizon", [f"{horizon!r}: must be a positive number of seconds"])
    problems = [f"step {h:g} does not divide the largest step {largest:g}" for h in steps
                if abs(largest / h - round(largest / h)) > 1e-9]  # fmt: skip
    if abs(horizon / largest - round(horizon / largest)) > 1e-9:
        problems.append(f"horizon {horizon:g} s is not a whole number of the largest step {largest:g} s")
    if problems:
        raise ScenarioError(sc.path, problems)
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
                (out / "methods.json").write_text(json.dumps(data["methods"], indent=2) + "\n")
                with open(out / "regress.md", "a") as f:
                    f.write("\n## Coupling methods: error vs wall time\n\n")
                    f.write(study.methods_table(data["methods"]) + "\n")
    rows = []
    for r in data["rows"]:
        row = {"step": r["step"], "wall_time": r["wall_time"], "complete": r["complete"]}
        for v in data["variables"]:
            row |= {f"{v} max": r[v]["max"], f"{v} rms": r[v]["rms"], f"{v} order": r[v].get("order")}
        rows.append(row)
    return Table(rows, title=f"{sc.name}: error vs step", data=data, folder=out)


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


def build(out=None, *, native: bool = False, strict: bool = False) -> list[Path]:
    """Build the FMUs and return their paths.

    Parameters
    ----------
    out : str or os.PathLike, optional
        The folder to write (default ``fmus/build/``, with ``native`` ``fmus/build/native/``).
    native : bool
        The native C FMUs (no Python at run time; linux64 and, with mingw-w64, win64 binaries, and
        ``sources/``) instead of the pythonfmu ones.
    strict : bool
        Fail (``BuildError``) where a binary cannot be built: the compiled kernels of the pythonfmu FMUs,
        or the win64 binaries of the native ones. Without it the FMUs are written all the same, and a
        warning on stderr (and, for the native ones, ``.warnings``) says what is missing.

    Returns
    -------
    list of pathlib.Path
        The FMUs written; ``.warnings`` lists what they lack.
    """
    from .fmus import builder, native_build

    if native:
        out = Path(out).resolve() if out else native_build.DEFAULT_OUT
        check_writable(out, "--out", folder=True)
        try:
            built = native_build.build(out, win64=True if strict else None)
        except native_build.NativeBuildError as exc:
            raise BuildError(str(exc)) from exc
        paths = BuildResult(path for path, _ in built)
        paths.platforms = {path: platforms for path, platforms in built}
        if any("win64" not in platforms for _, platforms in built):
            paths.warnings.append(
                f"no win64 binaries: {native_build.MINGW} is not on PATH (Debian: apt-get install "
                "gcc-mingw-w64-x86-64); the FMUs' sources/ still build on Windows"
            )
        return paths
    out = Path(out).resolve() if out else builder.DEFAULT_OUT
    check_writable(out, "--out", folder=True)
    if strict:
        from .fmus import native as kernels

        try:
            kernels.bundle_files()  # what the FMUs would bundle: a library compiled here and verified
        except kernels.KernelError as exc:
            raise BuildError(f"--strict: the compiled kernels cannot be built: {exc}") from exc
    paths = BuildResult(builder.build(out))  # without kernels it warns on stderr itself
    import shutil

    from .fmus import native as kernels

    if shutil.which(kernels.MINGW) is None:
        paths.warnings.append(
            f"no win64 kernels in the FMUs: {kernels.MINGW} is not on PATH (Debian: apt-get install "
            "gcc-mingw-w64-x86-64); on Windows they compute in Python, with the same results, slower"
        )
    return paths


class BuildResult(list):
    """The FMUs ``build`` wrote (a list of paths), with ``warnings`` about what they lack."""

    def __init__(self, paths=()):
        super().__init__(paths)
        self.warnings: list[str] = []
        self.platforms: dict = {}


class BuildError(RuntimeError):
    """An FMU could not be built as asked (``strict``, or a compiler that failed); a failure of pythonfmu's
    builder itself is ``fmus.builder.BuildFailed``."""
