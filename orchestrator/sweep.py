"""Parameter sweeps and Monte Carlo over co-simulation runs, on Dask (``dask.distributed``).

A sweep file (TOML) names a base scenario, axes, and the metrics to collect::

    base = "iso8608-b-60kmh.toml"          # relative to this file
    mode = "grid"                          # "grid", "monte-carlo" or "both" (grid x samples)
    samples = 20                           # Monte Carlo samples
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

import hashlib
import itertools
import json
import math
import os
import tempfile
import time
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from .errors import ScenarioError

MODES = ("grid", "monte-carlo", "both")
DISTRIBUTIONS = {"uniform": ("low", "high"), "normal": ("mean", "std"), "choice": ("values",)}


def _keys(*toml: str):
    """The sweep file's keys a field is read from: the allowed keys are derived from the fields."""
    return {"toml": toml}


@dataclass(frozen=True)
class Axis:
    name: str = field(metadata=_keys("name"))
    #: ``parameter = "component.parameter"`` gives both
    component: str = field(metadata=_keys("parameter"))
    parameter: str = field(metadata=_keys("parameter"))
    #: grid values, listed or as ``range = [start, stop, count]``
    values: tuple | None = field(default=None, metadata=_keys("values", "range"))
    #: Monte Carlo distribution
    distribution: dict | None = field(default=None, metadata=_keys("distribution"))


@dataclass(frozen=True)
class Sweep:
    path: Path
    base: Path = field(metadata=_keys("base"))
    mode: str = field(metadata=_keys("mode"))
    samples: int = field(metadata=_keys("samples"))
    seed: int = field(metadata=_keys("seed"))
    stop_time: float | None = field(metadata=_keys("stop_time"))
    metrics: tuple = field(metadata=_keys("metrics"))
    axes: tuple = field(default_factory=tuple, metadata=_keys("axis"))

    def cases(self) -> list[dict]:
        """Every case: ``{"case": id, "values": {axis: value}}``; the id hashes the values (stable for resume)."""
        grid = [a for a in self.axes if a.values is not None]
        mc = [a for a in self.axes if a.distribution is not None]
        points = [
            dict(zip([a.name for a in grid], combo)) for combo in itertools.product(*[a.values for a in grid])
        ]
        if self.mode == "grid" or not mc:
            draws = [{}]
        else:
            rng = np.random.Generator(np.random.PCG64(self.seed))
            draws = []
            for _ in range(self.samples):
                d = {}
                for a in mc:
                    dist = a.distribution
                    if dist["kind"] == "uniform":
                        d[a.name] = float(rng.uniform(dist["low"], dist["high"]))
                    elif dist["kind"] == "normal":
                        d[a.name] = float(rng.normal(dist["mean"], dist["std"]))
                    else:
                        d[a.name] = dist["values"][int(rng.integers(len(dist["values"])))]
                draws.append(d)
        if self.mode == "monte-carlo":
            points = [{}]
        cases = []
        for p in points:
            for d in draws:
                values = {**p, **d}
                key = json.dumps(values, sort_keys=True)
                cases.append({"case": hashlib.sha256(key.encode()).hexdigest()[:12], "values": values})
        return cases


def _file_keys(cls) -> set:
    return {k for f in fields(cls) for k in f.metadata.get("toml", ())}


_TOP, _AXIS = _file_keys(Sweep), _file_keys(Axis)


def load(path) -> Sweep:
    """Read and validate a sweep file; raise ``ScenarioError`` listing every problem."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except OSError as exc:
        raise ScenarioError(path, [f"cannot read the sweep file: {exc.strerror or exc}"]) from exc
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ScenarioError(path, [f"not valid TOML: {exc}"]) from exc
    problems = []
    for k in data:
        if k not in _TOP:
            problems.append(f"{k}: unknown key (allowed: {', '.join(sorted(_TOP))})")
    base = data.get("base")
    base_path = path
    if not isinstance(base, str) or not base:
        problems.append(f"base = {base!r}: must name the base scenario file (relative to {path.parent})")
    else:
        base_path = (path.parent / base).resolve()
        if not base_path.is_file():
            problems.append(f"base = {base!r}: no such file {base_path}")
    mode = data.get("mode", "grid")
    if not isinstance(mode, str) or mode not in MODES:
        problems.append(f"mode = {mode!r}: must be one of {', '.join(MODES)}")
    samples, seed = data.get("samples", 10), data.get("seed", 0)
    for key, v, lo in (("samples", samples, 1), ("seed", seed, 0)):
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            problems.append(f"{key} = {v!r}: must be an integer >= {lo}")
    stop = data.get("stop_time")
    if stop is not None and (
        isinstance(stop, bool) or not isinstance(stop, (int, float)) or not math.isfinite(stop) or stop <= 0
    ):
        problems.append(f"stop_time = {stop!r}: must be a finite number > 0 [s]")
    from . import metrics as _m

    known = _m.NAMES
    mets = data.get("metrics", ["rms_acceleration", "max_abs_rsd", "max_rtf", "rms_command"])
    if not isinstance(mets, list) or not mets or not all(isinstance(m, str) for m in mets):
        problems.append(f"metrics = {mets!r}: must be a non-empty list of metric names")
        mets = []
    for m in mets:
        if m not in known:
            problems.append(f"metrics: {m!r} is not a metric (metrics: {', '.join(known)})")
    axes = []
    raw = data.get("axis", [])
    if not isinstance(raw, list) or not raw:
        problems.append("axis: at least one [[axis]] table is needed")
        raw = []
    names = set()
    for i, a in enumerate(raw):
        where = f"axis[{i}]"
        if not isinstance(a, dict):
            problems.append(f"{where} = {a!r}: must be a table")
            continue
        for k in a:
            if k not in _AXIS:
                problems.append(f"{where}.{k}: unknown key (allowed: {', '.join(sorted(_AXIS))})")
        name, param = a.get("name"), a.get("parameter")
        if not isinstance(name, str) or not name or name in names:
            problems.append(f"{where}.name = {name!r}: must be a unique non-empty string")
        else:
            names.add(name)
        if not isinstance(param, str) or param.count(".") != 1:
            problems.append(f'{where}.parameter = {param!r}: must be "component.parameter"')
            continue
        comp, par = param.split(".")
        kinds = [k for k in ("values", "range", "distribution") if k in a]
        if len(kinds) != 1:
            problems.append(
                f"{where}: needs exactly one of values, range, distribution (has {kinds or 'none'})"
            )
            continue
        kind = kinds[0]
        if kind == "values":
            v = a["values"]
            if not isinstance(v, list) or not v or any(isinstance(x, (list, dict)) for x in v):
                problems.append(f"{where}.values = {v!r}: must be a non-empty list of numbers or strings")
                continue
            if any(isinstance(x, float) and not math.isfinite(x) for x in v):
                problems.append(f"{where}.values = {v!r}: must be finite")
                continue
            axes.append(Axis(name, comp, par, values=tuple(v)))
        elif kind == "range":
            r = a["range"]
            ok = (
                isinstance(r, dict)
                and set(r) == {"start", "stop", "num"}
                and all(
                    isinstance(r[k], (int, float)) and not isinstance(r[k], bool) and math.isfinite(r[k])
                    for k in r
                )
                and isinstance(r["num"], int)
                and r["num"] >= 1
            )
            if not ok:
                problems.append(
                    f"{where}.range = {r!r}: must be {{start = number, stop = number, num = integer >= 1}}"
                )
                continue
            axes.append(
                Axis(
                    name,
                    comp,
                    par,
                    values=tuple(float(x) for x in np.linspace(r["start"], r["stop"], r["num"])),
                )
            )
        else:
            d = a["distribution"]
            dkind = d.get("kind") if isinstance(d, dict) else None
            if not isinstance(dkind, str) or dkind not in DISTRIBUTIONS:
                problems.append(
                    f"{where}.distribution = {d!r}: kind must be one of {', '.join(DISTRIBUTIONS)}"
                )
                continue
            need = DISTRIBUTIONS[dkind]
            if set(d) != {"kind", *need}:
                problems.append(f"{where}.distribution: {dkind} takes exactly {', '.join(need)}")
                continue
            if dkind == "choice":
                if not isinstance(d["values"], list) or not d["values"]:
                    problems.append(
                        f"{where}.distribution.values = {d['values']!r}: must be a non-empty list"
                    )
                    continue
            elif not all(
                isinstance(d[k], (int, float)) and not isinstance(d[k], bool) and math.isfinite(d[k])
                for k in need
            ):
                problems.append(f"{where}.distribution: {', '.join(need)} must be finite numbers")
                continue
            elif dkind == "uniform" and not d["low"] < d["high"]:
                problems.append(f"{where}.distribution: low = {d['low']!r} must be < high = {d['high']!r}")
                continue
            elif dkind == "normal" and not d["std"] > 0:
                problems.append(f"{where}.distribution.std = {d['std']!r}: must be > 0")
                continue
            axes.append(Axis(name, comp, par, distribution=dict(d)))
    if mode != "grid" and not any(a.distribution for a in axes) and not problems:
        problems.append(f"mode = {mode!r}: needs at least one axis with a distribution")
    if mode == "grid" and any(a.distribution for a in axes):
        problems.append('mode = \'grid\': an axis has a distribution; use mode = "monte-carlo" or "both"')
    if problems:
        raise ScenarioError(path, problems)
    return Sweep(
        path,
        base_path,
        mode,
        samples,
        seed,
        float(stop) if stop is not None else None,
        tuple(mets),
        tuple(axes),
    )


# ---- the payload that travels to the workers --------------------------------------------------------------
def payload(sweep: Sweep) -> dict:
    """The base scenario and its system, with the FMU files as bytes, self-contained for any worker."""
    return scenario_payload(sweep.base)


def scenario_payload(path: Path) -> dict:
    """The scenario at ``path`` and its system, with the FMU files as bytes, self-contained for any worker."""
    from . import cosim, scenario

    path = Path(path)
    base = scenario.load(path)
    system, mds, params = cosim.load_system(base)  # builds our FMUs if needed; checks everything once
    fmus = {c.name: c.source.read_bytes() for c in system.components}
    return {
        "scenario_text": path.read_text(),
        "scenario_name": base.name,
        "ssd_text": system.path.read_text(),
        "fmus": fmus,
        "sources": {c.name: c.source_text for c in system.components},
    }


def materialise(p: dict) -> Path:
    """Write the payload's FMUs and SSD into a per-content cache folder on this machine; the scenario path."""
    h = hashlib.sha256()
    for name in sorted(p["fmus"]):
        h.update(name.encode())
        h.update(p["fmus"][name])
    h.update(p["ssd_text"].encode())
    h.update(p["scenario_text"].encode())
    folder = Path(tempfile.gettempdir()) / f"pneucosim-sweep-{h.hexdigest()[:16]}"
    scenario_path = folder / f"{p['scenario_name']}.toml"
    if not scenario_path.exists():
        folder.mkdir(parents=True, exist_ok=True)
        ssd = p["ssd_text"]
        for name, data in p["fmus"].items():
            target = folder / f"{name}.fmu"
            target.write_bytes(data)
            ssd = ssd.replace(f'source="{p["sources"][name]}"', f'source="{target.name}"')
        (folder / "system.ssd").write_text(ssd)
        import re

        text = re.sub(r"(?m)^system\s*=.*$", 'system = "system.ssd"', p["scenario_text"])
        tmp = folder / f".{os.getpid()}.toml"
        tmp.write_text(text)
        tmp.replace(scenario_path)
    return scenario_path


def run_case(p: dict, case: dict, axes: list, metric_names: list, stop_time) -> dict:
    """One case, anywhere: never raises; the row says ``ok``, ``incomplete`` or ``failed`` and why."""
    t0 = time.perf_counter()
    row = {"case": case["case"], **case["values"], "status": "failed", "error": ""}
    try:
        from . import cosim, metrics, scenario

        sc = scenario.load(materialise(p))
        params = {k: dict(v) for k, v in sc.parameters.items()}
        for name, comp, par in axes:
            params.setdefault(comp, {})[par] = case["values"][name]
        sc = sc.with_changes(parameters=params, **({"stop_time": stop_time} if stop_time else {}))
        result = cosim.simulate(sc, build=False)
        m = metrics.compute(result.signals)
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


def run_serial(sweep: Sweep, cases=None) -> list[dict]:
    """The same cases in this process, one after another (the reference for the distributed run)."""
    p = payload(sweep)
    return [
        run_case(p, c, _axes(sweep), list(sweep.metrics), sweep.stop_time) for c in (cases or sweep.cases())
    ]


def check_axes(sweep: Sweep) -> None:
    """Every axis names a component of the base scenario's system and a parameter of that FMU: refused
    (``ScenarioError``, exit 2) before any case starts, rather than as every case failing."""
    from . import cosim, scenario
    from .errors import ScenarioError

    system, mds, _ = cosim.load_system(scenario.load(sweep.base))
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
    from . import cosim, scenario

    base = scenario.load(sweep.base)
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


#: how long to wait for a remote scheduler to answer [s]
SCHEDULER_TIMEOUT = 20


def _run_on_dask(sweep: Sweep, todo: list, *, workers, scheduler, progress):
    """Yield each case's row as it finishes; a task that fails outside ``run_case`` (its worker died) too."""
    task = (run_case, _axes(sweep), list(sweep.metrics), sweep.stop_time)
    yield from run_tasks(payload(sweep), todo, task, workers=workers, scheduler=scheduler, progress=progress)


def run_tasks(p: dict, todo: list, task: tuple, *, workers, scheduler, progress):
    """``task[0](remote payload, case, *task[1:])`` for every case of ``todo`` on Dask worker processes (a
    local cluster of ``workers``, or the cluster at ``scheduler``); yield each row as it ends, a row for a
    case whose worker died too. Sweeps and tunings run their cases through here."""
    import dask
    from dask.distributed import Client, LocalCluster

    cluster = None
    if scheduler:
        try:
            client = Client(scheduler, timeout=SCHEDULER_TIMEOUT)
        except (OSError, TimeoutError) as exc:
            from .errors import ScenarioError

            raise ScenarioError(
                "--scheduler", [f"{scheduler!r}: no Dask scheduler answers there ({exc})"]
            ) from exc
    else:
        # a case that kills its worker is data: fail its task at the first death instead of killing more.
        # A worker holds only the task it runs (saturation 1.0), so the death is blamed on that case alone
        # and not on the cases queued behind it.
        config = {"distributed.scheduler.allowed-failures": 0, "distributed.scheduler.worker-saturation": 1.0}
        with dask.config.set(config):
            cluster = LocalCluster(
                n_workers=workers or os.cpu_count() or 1,
                threads_per_worker=1,
                processes=True,
                dashboard_address="127.0.0.1:0",  # a free port: two clusters at once do not collide
            )
        client = Client(cluster)
    try:
        yield from _gather_rows(client, todo, p, progress, task)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
            # workers stopped in the middle of a case could not clean up: their processes are gone now
            from .runfolder import remove_dead_extractions

            remove_dead_extractions()


#: how often a case lost with a worker it did not kill (a finished result or the scattered inputs went
#: down with the process another case killed) is run again before it is recorded as failed
LOST_CASE_RETRIES = 3


def _gather_rows(client, todo: list, p: dict, progress, task: tuple):
    """Run ``todo`` on the cluster, yield each row as its task ends.

    No more cases are handed out than the cluster has worker threads: a worker then holds only the case it
    runs, and when it dies (``KilledWorker``) that case alone is to blame. Any other loss -- a finished
    result or the scattered inputs gone down with a process another case killed -- is the cluster's, and
    the case runs again (at most ``LOST_CASE_RETRIES`` times).
    """
    from dask.distributed import KilledWorker, wait

    from .runfolder import checkpoint

    state = {"remote": None}

    def submit(case, attempt):
        # a dict scatters as one future per value; any of them lost (with the only worker holding it)
        # means scattering again
        if state["remote"] is None or any(f.status != "finished" for f in state["remote"].values()):
            state["remote"] = client.scatter(p, broadcast=True)
        fut = client.submit(
            task[0], state["remote"], case, *task[1:], key=f"case-{case['case']}-{attempt}", pure=False
        )
        running[fut] = (case, attempt)

    waiting = [(c, 0) for c in reversed(todo)]  # popped from the end: in sweep order
    running: dict = {}
    finished = 0
    while waiting or running:
        checkpoint()  # at least every 0.1 s: a signal is seen at once (runfolder.STOP)
        slots = max(1, sum(client.nthreads().values()))
        while waiting and len(running) < slots:
            submit(*waiting.pop())
        try:
            wait(list(running), timeout=0.1, return_when="FIRST_COMPLETED")
        except TimeoutError:
            pass
        for fut in [f for f in running if f.done()]:
            case, attempt = running.pop(fut)
            try:
                row = fut.result()
            except Exception as exc:
                if not isinstance(exc, KilledWorker) and attempt < LOST_CASE_RETRIES:
                    waiting.append((case, attempt + 1))
                    continue
                row = {"case": case["case"], **case["values"], "status": "failed"}
                row["error"] = (
                    f"worker process died: {type(exc).__name__}: {' '.join(str(exc).split())[:300]}"
                )
                row["wall_time"] = None
            finished += 1
            yield row
            if progress:
                progress(finished, len(todo))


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
    import csv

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
        import pyarrow as pa
        import pyarrow.parquet as pq

        pq.write_table(pa.table({c: [r.get(c) for r in rows] for c in cols}), out_dir / "sweep.parquet")
        files.append(out_dir / "sweep.parquet")
    except ImportError:
        pass
    files += plots(sweep, rows, out_dir)
    return files


def plots(sweep: Sweep, rows: list[dict], out_dir: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    from .report import pyplot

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
