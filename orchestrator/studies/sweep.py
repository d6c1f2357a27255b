"""Parameter sweeps and Monte Carlo over co-simulation runs, on Dask (``dask.distributed``).

A sweep file (TOML) names a base scenario, axes, and the metrics to collect::

    base = "iso8608-b-60kmh.toml"          # relative to this file
    mode = "grid"                          # "grid", "monte-carlo" or "both" (grid x samples)
    samples = 20                           # Monte Carlo samples (at most 100 000 cases in all)
    seed = 1                               # seed of the Monte Carlo draws
    stop_time = 2.0                        # optional: override the base scenario's stop time [s]
    metrics = ["rms_acceleration", "max_abs_rsd"]

    [[axis]]
    name = "mass"                          # column in the results
    parameter = "plant.m_s0"               # component.parameter
    values = [450.0, 550.0, 650.0]         # or range = {start = 450.0, stop = 650.0, num = 3}
                                           # or distribution = {kind = "uniform", low = 450.0, high = 650.0}
                                           #    (kinds: uniform, normal with mean/std, choice with values)

Each case is one co-simulation in a Dask worker *process* (pythonfmu FMUs hold the GIL: threads would not
run them in parallel). The FMUs travel with the tasks (scattered once, cached on each worker by content
hash) so a remote cluster needs only pneucosim installed, not the files. A failed case never stops the
sweep; every finished case is appended to ``cases.jsonl`` at once, so re-running with the same ``--out``
skips what is done (resume).
"""

from __future__ import annotations

import csv
import hashlib
import json
import os
import time
from pathlib import Path

from ..engine.errors import ScenarioError
from . import cosim, metrics
from .paper_figures import pyplot
from .sweep_file import DISTRIBUTIONS, MODES, Axis, Sweep, load  # noqa: F401 (this module's interface)
from .tasks import materialise, run_tasks, scenario_payload


# ---- the payload that travels to the workers --------------------------------------------------------------
def payload(sweep: Sweep) -> dict:
    """The base scenario and its system, with the FMU files as bytes, self-contained for any worker."""
    return scenario_payload(sweep.base)


def run_case(p: dict, case: dict, axes: list, metric_names: list, stop_time) -> dict:
    """One case, anywhere: never raises; the row says ``ok``, ``incomplete`` or ``failed`` and why."""
    t0 = time.perf_counter()
    row = {"case": case["case"], **case["values"], "status": "failed", "error": ""}
    try:
        sc = cosim.load(materialise(p), build=False)
        params = {k: dict(v) for k, v in sc.parameters.items()}
        for name, comp, par in axes:
            params.setdefault(comp, {})[par] = case["values"][name]
        sc = sc.with_changes(parameters=params, **({"stop_time": stop_time} if stop_time else {}))
        result = cosim.simulate(sc, build=False)
        m = metrics.compute(result.signals, limits=result.metadata.get("limits"))
        for k in metric_names:
            row[k] = m.get(k)
        row["status"] = "ok" if result.complete else "incomplete"
        row["error"] = (result.error or "").splitlines()[0] if result.error else ""
    except Exception as exc:  # a failed case is data, not a crash of the sweep
        row["error"] = " ".join(str(exc).split())[:500]
    row["wall_time"] = time.perf_counter() - t0
    return row


def _axes(sweep: Sweep) -> list:
    return [(a.name, a.component, a.parameter) for a in sweep.axes]


def check_axes(sweep: Sweep) -> None:
    """Every axis names a component of the base scenario's system and a parameter of that FMU: refused
    (``ScenarioError``, exit 2) before any case starts, rather than as every case failing."""
    system, mds, _ = cosim.load_system(cosim.load(sweep.base))
    problems = []
    for a in sweep.axes:
        if a.component not in mds:
            names = ", ".join(c.name for c in system.components)
            problems.append(f"axis {a.name!r}: no component {a.component!r} in the system (it has {names})")
            continue
        params = {v.name for v in mds[a.component].modelVariables if v.causality == "parameter"}
        if a.parameter not in params:
            problems.append(
                f"axis {a.name!r}: {a.component}.{a.parameter} is not a parameter of "
                f"{mds[a.component].modelName} (it has {', '.join(sorted(params))})"
            )
    if problems:
        raise ScenarioError(sweep.path, problems)


def context(sweep: Sweep) -> str:
    """What every case of ``sweep`` shares, as a hash: the base scenario's text, the system's, every FMU's
    content, the stop time, the metrics asked and the axes (name -> component.parameter). A case's identity is
    this and its values: a change to any of them makes the old result stale, never silently reused."""
    base = cosim.load(sweep.base)
    system, _, _ = cosim.load_system(base)
    h = hashlib.sha256()
    for part in (
        sweep.base.read_bytes(),
        system.path.read_bytes(),
        *(
            f"{c.name}:{hashlib.sha256(c.source.read_bytes()).hexdigest()}".encode()
            for c in system.components
        ),
        json.dumps([sweep.stop_time, list(sweep.metrics), _axes(sweep)]).encode(),
    ):
        h.update(hashlib.sha256(part).digest())
    return h.hexdigest()


def specification(sweep: Sweep, context_hash: str) -> str:
    """The whole sweep as a hash: what every case shares (``context``) and every case's values. Recorded in
    the folder's ``metadata.json``; resuming needs only each case's ``identity``."""
    key = json.dumps({"context": context_hash, "cases": sweep.cases()}, sort_keys=True, default=repr)
    return hashlib.sha256(key.encode()).hexdigest()


def identity(context_hash: str, case: dict) -> str:
    """The identity of one effective case (see ``context``)."""
    key = context_hash + json.dumps(case["values"], sort_keys=True)
    return hashlib.sha256(key.encode()).hexdigest()[:24]


def resumable(rows: dict, sweep: Sweep, context_hash: str, *, retry_failed: bool = False) -> dict:
    """The rows of ``cases.jsonl`` that are results of this sweep's cases as they stand now: case -> row."""
    out = {}
    for c in sweep.cases():
        row = rows.get(c["case"])
        if row is not None and row.get("identity") == identity(context_hash, c):
            if not (retry_failed and row.get("status") != "ok"):
                out[c["case"]] = row
    return out


def run(
    sweep: Sweep,
    out_dir: Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    progress=None,
    retry_failed: bool = False,
) -> list[dict]:
    """Run every case that ``out_dir/cases.jsonl`` holds no current result of, on Dask; write the table and
    plots; return all rows.

    ``cases.jsonl`` is first rewritten to hold only current results (stale ones and a line cut short by a
    kill are dropped), then each finished case is appended at once. A case whose worker process dies is
    recorded as failed with the cause, and the sweep goes on; a resume runs it again only with
    ``retry_failed``.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    ctx = context(sweep)
    logged = read_rows(out_dir)
    done = resumable(logged, sweep, ctx, retry_failed=retry_failed)
    _rewrite_log(out_dir / "cases.jsonl", [r for r in logged.values() if done.get(r["case"]) is r])
    todo = [c for c in sweep.cases() if c["case"] not in done]
    if todo:
        by_case = {c["case"]: c for c in todo}
        with open(out_dir / "cases.jsonl", "a") as log:
            for row in _run_on_dask(sweep, todo, workers=workers, scheduler=scheduler, progress=progress):
                row["identity"] = identity(ctx, by_case[row["case"]])
                log.write(json.dumps(row) + "\n")
                log.flush()
                done[row["case"]] = row
    rows = [done[c["case"]] for c in sweep.cases() if c["case"] in done]
    write_table(sweep, rows, out_dir)
    return rows


def _run_on_dask(sweep: Sweep, todo: list, *, workers, scheduler, progress):
    """Yield each case's row as it finishes; a task that fails outside ``run_case`` (its worker died) too."""
    task = (run_case, _axes(sweep), list(sweep.metrics), sweep.stop_time)
    yield from run_tasks(payload(sweep), todo, task, workers=workers, scheduler=scheduler, progress=progress)


def read_rows(out_dir: Path) -> dict:
    """case -> row of ``cases.jsonl``; a line that is not whole JSON (cut short by a kill) is skipped."""
    rows = {}
    path = Path(out_dir) / "cases.jsonl"
    if path.exists():
        for line in path.read_text().splitlines():
            try:
                row = json.loads(line)
                rows[row["case"]] = row
            except (ValueError, KeyError, TypeError):
                continue
    return rows


def _rewrite_log(path: Path, rows) -> None:
    """``cases.jsonl`` with exactly ``rows``, replaced atomically."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text("".join(json.dumps(r) + "\n" for r in rows))
    tmp.replace(path)


def write_table(sweep: Sweep, rows: list[dict], out_dir: Path) -> list[Path]:
    """``sweep.csv`` (and ``sweep.parquet`` if pyarrow is installed) and the summary plots."""
    cols = ["case"] + [a.name for a in sweep.axes] + list(sweep.metrics) + ["status", "error", "wall_time"]
    files = [out_dir / "sweep.csv"]
    with open(files[0], "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for r in rows:
            w.writerow(
                [
                    repr(r.get(c)) if isinstance(r.get(c), float) else ("" if r.get(c) is None else r.get(c))
                    for c in cols
                ]
            )
    try:
        import pyarrow as pa  # optional: the parquet table only where pyarrow is installed
        import pyarrow.parquet as pq  # optional: as above

        pq.write_table(pa.table({c: [r.get(c) for r in rows] for c in cols}), out_dir / "sweep.parquet")
        files.append(out_dir / "sweep.parquet")
    except ImportError:
        pass
    files += plots(sweep, rows, out_dir)
    return files


def plots(sweep: Sweep, rows: list[dict], out_dir: Path) -> list[Path]:
    plt = pyplot()

    ok = [r for r in rows if r["status"] == "ok"]
    files = []
    for m in sweep.metrics:
        fig, axs = plt.subplots(1, len(sweep.axes), figsize=(4 * len(sweep.axes), 3.2), squeeze=False)
        for ax, a in zip(axs[0], sweep.axes):
            xs = [r[a.name] for r in ok if r.get(m) is not None]
            ys = [r[m] for r in ok if r.get(m) is not None]
            if xs and all(isinstance(x, (int, float)) for x in xs):
                ax.plot(xs, ys, "o", ms=4)
            elif xs:
                labels = sorted({str(x) for x in xs})
                ax.plot([labels.index(str(x)) for x in xs], ys, "o", ms=4)
                ax.set_xticks(range(len(labels)), labels)
            ax.set_xlabel(f"{a.name} ({a.component}.{a.parameter})")
            ax.set_ylabel(m)
            ax.grid(True, alpha=0.3)
        fig.tight_layout()
        path = out_dir / f"{m}_vs_axes.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        files.append(path)
        if sweep.mode != "grid":
            fig, ax = plt.subplots(figsize=(5, 3.2))
            ax.hist([r[m] for r in ok if r.get(m) is not None], bins=20)
            ax.set_xlabel(m)
            ax.set_ylabel("cases")
            fig.tight_layout()
            path = out_dir / f"{m}_distribution.png"
            fig.savefig(path, dpi=100)
            plt.close(fig)
            files.append(path)
    return files
