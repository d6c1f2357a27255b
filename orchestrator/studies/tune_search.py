"""The search of ``pneucosim tune`` (``tune.py`` defines the spec, ``tune_score.py`` the evaluation and the
score): seeded differential evolution proposing candidates, a population at a time evaluated as Dask tasks,
every finished evaluation appended to ``evaluations.jsonl`` and read back instead of run again when the same
tuning is re-run into the same folder; at the end ``tuning.json``, ``convergence.png`` and ``tuned.toml``."""

from __future__ import annotations

import hashlib
import json
import math
import os
import sys
from pathlib import Path

from .tasks import run_tasks, scenario_payload
from .tune import Tuning
from .tune_design import start_point, start_values
from .tune_output import convergence_plot, write_scenario
from .tune_score import FAILED, evaluate, evaluate_case

LOG = "evaluations.jsonl"


def context(t: Tuning, p: dict) -> str:
    """A hash of everything an evaluation depends on: the FMUs, the system, the base scenario, the spec."""
    h = hashlib.sha256()
    for name in sorted(p["fmus"]):
        h.update(name.encode() + hashlib.sha256(p["fmus"][name]).digest())
    h.update(p["ssd_text"].encode() + p["scenario_text"].encode())
    # a tuning without a road set hashes as it did before there were road sets; the held-out cases change
    # no evaluation
    spec = {k: v for k, v in vars(t).items() if k not in ("base", "path", "budget", "held_out")}
    if not t.cases:
        del spec["cases"]
    if t.max_base_rms is None:  # as it hashed before there was a bar
        del spec["max_base_rms"]
    if any(prm.start is not None for prm in t.params):
        spec["start"] = [prm.start for prm in t.params]
    h.update(json.dumps(spec, sort_keys=True, default=repr).encode())
    return h.hexdigest()[:16]


def specification(t: Tuning, p: dict) -> str:
    """The whole tuning as a hash: what an evaluation depends on (``context``) and the budget, which sets
    the population and so the candidates. A tuning folder resumes only the tuning of this hash."""
    key = json.dumps({"context": context(t, p), "budget": t.budget}, sort_keys=True)
    return hashlib.sha256(key.encode()).hexdigest()


def _case(t: Tuning, ctx: str, x) -> dict:
    values = {prm.name: prm.value(float(u)) for prm, u in zip(t.params, x)}
    key = hashlib.sha256((ctx + json.dumps(values, sort_keys=True)).encode()).hexdigest()[:12]
    return {"case": key, "values": values}


def _read_log(path: Path, ctx: str) -> dict:
    """case -> row of the log for the evaluations of context ``ctx``.

    The log is first rewritten without any line that is not a whole row (one cut short by a kill): the
    next row is then appended on a line of its own, not joined to the fragment (and lost with it)."""
    rows, whole = {}, []
    if path.exists():
        text = path.read_text()
        for line in text.splitlines():
            try:
                row = json.loads(line)
                case = row["case"]
            except (ValueError, KeyError, TypeError):  # a line cut short by a kill
                continue
            whole.append(line)
            if row.get("context") == ctx:
                rows[case] = row
        if text != "".join(line + "\n" for line in whole):
            tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
            tmp.write_text("".join(line + "\n" for line in whole))
            tmp.replace(path)
    return rows


class _Generations:
    """Differential evolution's population evaluator: each generation's new candidates run as Dask tasks,
    every finished one appended to the log at once, the others read back from it."""

    def __init__(self, t: Tuning, ctx: str, p: dict, done: dict, out_dir: Path, **cluster):
        self.t, self.ctx, self.p, self.done, self.out_dir, self.cluster = t, ctx, p, done, out_dir, cluster
        self.baseline = None  #: the road set's passive runs (``road_cases``), for the score
        self.history: list[dict] = []
        self.best, self.generation, self.run_now, self.last_run = None, 0, 0, 0

    def run(self, todo: list, task: tuple) -> None:
        """Run ``todo``'s cases as ``task``, each finished row appended to the log at once."""
        if not todo:
            return
        with open(self.out_dir / LOG, "a") as log:
            for row in run_tasks(self.p, todo, task, progress=None, **self.cluster):
                row["context"] = self.ctx
                log.write(json.dumps(row) + "\n")
                log.flush()
                self.done[row["case"]] = row

    def road_cases(self, kind: str, values: dict | None, sets=("base", "case", "held_out")) -> dict:
        """The road set's runs with ``values`` bound (None: the passive baseline), those not in the log run
        now: ``{set: {name: run}}`` (the base's name is "")."""
        t = self.t
        named = {"base": [""], "case": [c.name for c in t.cases], "held_out": [c.name for c in t.held_out]}
        items = []
        for set_ in sets:
            for name in named[set_]:
                key = json.dumps([self.ctx, kind, set_, name, values], sort_keys=True)
                items.append({"case": f"{kind}-{hashlib.sha256(key.encode()).hexdigest()[:12]}", "kind": kind,
                              "set": set_, "name": name, "values": values})  # fmt: skip
        self.run([i for i in items if i["case"] not in self.done], (evaluate_case, t))
        out: dict = {s: {} for s in sets}
        for i in items:
            row = self.done[i["case"]]
            error = row.get("error") or (row.get("run") or {}).get("error", "")
            if row["status"] != "ok" and values is None:  # no baseline, no score
                raise TuningFailed(
                    0, f"{kind} run of {i['set']} {i['name'] or t.base.name!r}: {error}", what=kind
                )
            out[i["set"]][i["name"]] = row.get("run") or {
                "complete": False,
                "rms_acceleration": None,
                "error": error,
            }
        return out

    def __call__(self, _func, xs) -> list[float]:
        cases = [_case(self.t, self.ctx, x) for x in xs]
        todo = list({c["case"]: c for c in cases if c["case"] not in self.done}.values())
        self.run_now += len(todo)
        task = (evaluate, self.t) if self.baseline is None else (evaluate, self.t, self.baseline)
        self.run(todo, task)
        scores = []
        for c in cases:
            row = self.done[c["case"]]
            self.history.append(row)
            s = row["score"] if row.get("score") is not None else FAILED
            scores.append(s)
            if self.best is None or s < self.best["score_value"]:
                self.best = {**row, "score_value": s}
        self.generation += 1
        self.last_run = len(todo)
        return scores


def _summary(t: Tuning, g: _Generations, message: str) -> dict:
    best = g.best
    return {
        "base": str(t.base),
        "params": [vars(prm) for prm in t.params],
        "best": {prm.name: best[prm.name] for prm in t.params},
        "score": best["score_value"],
        "runs": best.get("runs"),
        "penalties": best.get("penalties"),
        "evaluations": len(g.history),
        "run_now": g.run_now,  #: evaluations this invocation ran (the rest were read back)
        "generations": g.generation,
        "optimizer": {"method": "scipy.optimize.differential_evolution", "message": message},
        "context": g.ctx,
    }


class _Escape(BaseException):
    """Carries an error of a generation out through scipy, which would take some for its own (a
    ``TypeError`` becomes "The map-like callable must be of the form f(func, iterable)")."""

    def __init__(self, error: Exception):
        super().__init__(str(error))
        self.error = error


def run(t: Tuning, out_dir: Path, *, workers=None, scheduler=None, quiet=False, payload=None) -> dict:
    """Tune; write the results into ``out_dir``; return the summary (``tuning.json``). ``payload``: the
    base scenario's ``scenario_payload`` where the caller has it already."""
    out_dir = Path(out_dir)
    p = payload if payload is not None else scenario_payload(t.base)
    ctx = context(t, p)
    base_values = start_values(t)
    g = _Generations(t, ctx, p, _read_log(out_dir / LOG, ctx), out_dir, workers=workers, scheduler=scheduler)
    if t.cases:
        if not quiet:
            print(f"  the road set's passive baseline: the base, {len(t.cases)} cases, {len(t.held_out)} held out",
                  file=sys.stderr, flush=True)  # fmt: skip
        g.baseline = g.road_cases("baseline", None)

    def generation(func, xs):
        try:
            scores = g(func, xs)
        except Exception as exc:
            raise _Escape(exc) from exc
        if not quiet:
            print(f"  generation {g.generation}: {len(g.history)} evaluations ({g.last_run} run now), "
                  f"best score {g.best['score_value']:.4g}", file=sys.stderr, flush=True)  # fmt: skip
        return scores

    pop = t.population()
    try:
        res = _search(t, pop, base_values, generation)
    except _Escape as escape:
        raise escape.error from None
    failed = [row for row in g.history if _failed(row)]
    if g.history and len(failed) == len(g.history):
        # nothing was learnt: no candidate to ship (its score would be the failure score)
        for name in ("tuned.toml", "tuning.json", "convergence.png"):
            (out_dir / name).unlink(missing_ok=True)
        raise TuningFailed(len(g.history), _first_error(failed))
    summary = _summary(t, g, str(res.message))
    if t.cases:
        summary["road_set"] = _road_summary(t, g, summary["best"], quiet)
    (out_dir / "tuning.json").write_text(json.dumps(summary, indent=2, sort_keys=True) + "\n")
    convergence_plot(g.history, out_dir / "convergence.png", road_set=bool(t.cases))
    write_scenario(t, summary["best"], out_dir / "tuned.toml", score=summary["score"])
    return summary


def _road_summary(t: Tuning, g: _Generations, best: dict, quiet: bool) -> dict:
    """The best candidate on the road set, held-out cases run now, beside the passive car: per set and name,
    both runs and their ratio of RMS body acceleration."""
    if t.held_out and not quiet:
        print(f"  the best on {len(t.held_out)} held-out cases", file=sys.stderr, flush=True)
    tuned = g.best.get("cases") or {}
    held = g.road_cases("held_out", best, sets=("held_out",))["held_out"] if t.held_out else {}
    out: dict = {}
    for set_, runs in (("case", tuned), ("held_out", held)):
        out[set_] = {}
        for name, r in runs.items():
            p_ = g.baseline[set_][name]
            ratio = r["rms_acceleration"] / p_["rms_acceleration"] if r.get("rms_acceleration") else None
            out[set_][name] = {"tuned": r, "passive": p_, "ratio": ratio}
    return out


class TuningFailed(RuntimeError):
    """Every evaluation of a tuning failed (or a run of its passive baseline did): there is no tuned scenario
    to write (``tune`` exits 1)."""

    def __init__(self, n: int, error: str, what: str = "evaluations"):
        if what == "evaluations":
            text = f"every one of the {n} evaluations failed"
        else:
            text = f"a {what} run of the road set failed"
        super().__init__(f"{text}, so no tuned.toml was written; the first error: {error or 'none recorded'}")


def _failed(row: dict) -> bool:
    """The evaluation failed: an exception, or a run that did not complete (the failure score)."""
    return row.get("status") != "ok" or row.get("score") is None or "failed" in (row.get("penalties") or {})


def _first_error(rows: list[dict]) -> str:
    for row in rows:
        if row.get("error"):
            return row["error"]
        for label, r in (row.get("runs") or {}).items():
            if isinstance(r, dict) and r.get("error"):
                return f"{label}: {r['error']}"
    return ""


def _search(t: Tuning, pop: int, base_values: dict, generation):
    """Seeded differential evolution over the unit cube, ``generation`` evaluating each population."""
    from scipy.optimize import differential_evolution  # lazy: scipy.optimize only when a search runs

    return differential_evolution(
        lambda x: FAILED,  # never called: the generations compute every score (a population at a time)
        bounds=[(0.0, 1.0)] * len(t.params),
        x0=start_point(t, base_values),
        popsize=max(1, math.ceil(pop / len(t.params))),
        maxiter=max(1, t.budget // pop - 1),
        seed=t.seed,
        workers=generation,
        updating="deferred",
        polish=False,
        tol=0.0,
        atol=0.0,
    )
