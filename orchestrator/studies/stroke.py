"""How low the paper road's RMS body acceleration can go while the road set's 20 km/h bump stays within the
bump stop: the trade-off that decides whether a tuning can hold both (docs/tuning.md, "The paper road
against the bump stop").

    python -m pneucosim.orchestrator.studies.stroke [docs/tuning.md]     # from the repository root
    python -m pneucosim.orchestrator.studies.stroke --recorded            # the table from stroke.json alone

For each controller (``CONTROLLERS``: the proposed one and the LQR), a seeded search
(``scipy.optimize.differential_evolution``, the optimiser of ``pneucosim tune``) over the parameters, boxes
and start of its road-set tuning with the paper road's bar (``roads-*-barred.toml``), with the same budget
for both (``POPULATION`` x (``GENERATIONS`` + 1) candidates, the first the paper-road tuning itself). Each
candidate is judged in the monolithic reference, where no coupling error can help it, on two runs:

- the paper road (its scenario, 10 s): the RMS body acceleration, the figure a shipped tuning must keep at
  or below 0.169 m/s^2;
- the 20 km/h bump of the road set (``road-set.toml``: 5 cm high, 2 m long) over its first ``BUMP_HORIZON``
  s, the bump and what follows it: the largest compression from ride height, against the bump stop (the
  plant's stroke ``z_M``, 4 cm: ``limits.py``). The passive car stays within it, so a tuning that crosses it
  fails "no stroke event wherever passive has none".

Candidates are ranked feasible first (compression at or below the stop), by the paper road's RMS; the rest
after them, by how far they cross the stop (Deb's rule: no weight to choose). The search gives the best
feasible candidate found, and, from every candidate it judged, the least paper-road RMS at each compression
bound of ``BOUNDS_CM``: a frontier measured by one search of this budget, an upper bound on the true one,
not a proof that nothing better exists.

Writes ``scenarios/tunings/results/stroke.json`` (the best candidates, the frontier, the counts), the log
of every judged candidate beside it (``stroke.evaluations.jsonl.gz``, the same bytes from the same search)
and the page's ``<!-- stroke:begin -->`` ... ``<!-- stroke:end -->`` block; a test judges each controller's
start and best candidate within the stop again (``judge``) and checks the recorded figures.
"""

from __future__ import annotations

import functools
import gzip
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from scipy.optimize import differential_evolution
from scipy.stats import qmc

from . import cosim, doc_tables, reference, tune, tune_design
from .metrics import compute
from .tune import Tuning
from .tune_score import bind

BLOCK = doc_tables.block("stroke", prefix="")
RESULTS = Path("scenarios") / "tunings" / "results" / "stroke.json"
LOG = RESULTS.with_name("stroke.evaluations.jsonl.gz")
#: controller -> its road-set tuning with the paper road's bar: the parameters, boxes and start searched here
CONTROLLERS = {
    "proposed": Path("scenarios") / "tunings" / "roads-proposed-barred.toml",
    "LQR": Path("scenarios") / "tunings" / "roads-lqr-barred.toml",
}
BUMP_CASE = "bump 20 km/h"
#: [s] the bump (0.5 s to 0.86 s at 20 km/h) and the settling after it; the largest compression is in it
BUMP_HORIZON = 4.0
#: candidates per generation, the same for both controllers; the first is the paper-road tuning itself
POPULATION = 48
GENERATIONS = 9
SEED = 1
#: a reference needing more steps than this is judged failed (the paper road needs about 2.7e4)
MAX_STEPS = 100_000
#: [m] the bump stop of the road set's bump: the plant's stroke z_M (``judge`` reads each run's own)
STOP = 0.04
#: [cm] the compression bounds of the frontier besides the stop itself (its row: the best feasible candidate)
BOUNDS_CM = (3.5, 4.5, 5.0, 5.5)
#: the paper road's bar for a shipped tuning [m/s^2] (#25; today's 0.169 at 1 ms)
BAR = 0.169


@functools.cache
def _tuning(root: Path, controller: str) -> Tuning:
    return tune.load(root / CONTROLLERS[controller])


@functools.cache
def _scenarios(root: Path, controller: str):
    """The paper road and the bump, as ``controller``'s tuning runs them (before the candidate's values)."""
    t = _tuning(root, controller)
    base = cosim.load(t.base, build=False)
    bump = next(c for c in t.cases if c.name == BUMP_CASE).scenario(base).with_merged(stop_time=BUMP_HORIZON)
    return t, base, bump


def judge(root: Path, controller: str, values: dict) -> dict:
    """One candidate (parameter name -> value) of ``controller``: the paper road's RMS body acceleration,
    the bump's largest compression and its bump stop, both in the reference; ``ok`` False where a run did
    not finish."""
    t, base, bump = _scenarios(root, controller)
    out = {"values": values, "ok": False}
    try:
        road = reference.simulate(bind(t, base, values), max_steps=MAX_STEPS)
        if road.complete:
            hit = reference.simulate(bind(t, bump, values), max_steps=MAX_STEPS)
            if hit.complete:
                limits = hit.metadata["limits"]
                m = compute(hit.signals, limits=limits)
                out.update(ok=True, paper_rms=compute(road.signals)["rms_acceleration"],
                           compression=m["max_compression"], bump_stop=limits["bump_stop"])  # fmt: skip
    except Exception as exc:  # a refused or diverging candidate is data, as in a tuning
        out["error"] = " ".join(str(exc).split())[:300]
    return out


def rank(j: dict) -> float:
    """Deb's rule as one number: a feasible candidate's paper-road RMS (< 10), else 10 plus its excess over
    the bump stop in cm, else (failed) 1000."""
    if not j["ok"]:
        return 1000.0
    over = j["compression"] - j["bump_stop"]
    return j["paper_rms"] if over <= 0 else 10.0 + 100.0 * over


def _judge(job):
    return judge(*job)


def search(root: Path, controller: str, pool) -> list[dict]:
    """Every candidate the search judged, in order (the first: the paper-road tuning)."""
    t = _tuning(root, controller)
    ps = t.params
    x0 = np.array(tune_design.start_point(t, tune_design.start_values(t)))
    init = np.vstack([x0, qmc.LatinHypercube(d=len(ps), seed=SEED).random(POPULATION - 1)])
    judged: list[dict] = []

    def evaluate(_, xs):
        xs = [np.clip(x, 0.0, 1.0) for x in xs]
        js = list(
            pool.map(_judge, [(root, controller, {p.name: p.value(u) for p, u in zip(ps, x)}) for x in xs])
        )
        judged.extend(js)
        print(f"  {controller}: {len(judged)} judged, best {min(map(rank, judged)):.4f}", file=sys.stderr)
        return [rank(j) for j in js]

    differential_evolution(lambda x: 0.0, [(0.0, 1.0)] * len(ps), maxiter=GENERATIONS, seed=SEED,
                           init=init, workers=evaluate, updating="deferred", polish=False, tol=0.0)  # fmt: skip
    return judged


def summary(judged: list[dict]) -> dict:
    """What a search found (``judged``: its candidates in order, ``POPULATION`` per generation): its best
    candidates, the frontier, the candidates at or below ``BAR`` on the paper road (how many, and the least
    compression among them), and the generation (from 1) that last improved the best candidate within the
    stop."""
    ok = [j for j in judged if j["ok"]]
    feasible = [j for j in ok if j["compression"] <= j["bump_stop"]]
    best = min(feasible, key=lambda j: j["paper_rms"]) if feasible else None
    frontier = {}
    for c in BOUNDS_CM:
        within = [j for j in ok if j["compression"] <= c / 100]
        frontier[f"{c}"] = min(j["paper_rms"] for j in within) if within else None
    below = [j for j in ok if j["paper_rms"] <= BAR]
    return {
        "judged": len(judged),
        "failed": len(judged) - len(ok),
        "feasible": len(feasible),
        "start": judged[0],
        "best_feasible": best,
        "best_paper_rms": min(ok, key=lambda j: j["paper_rms"]),
        "frontier": frontier,
        "below_bar": {
            "candidates": len(below),
            "least_compression": min(j["compression"] for j in below) if below else None,
        },
        "last_improved_generation": None if best is None else judged.index(best) // POPULATION + 1,
    }


def measure(root: Path, workers: int = 2) -> tuple[dict, dict]:
    """Both searches: the result (``stroke.json``) and every candidate judged, per controller."""
    for c in CONTROLLERS:  # the FMUs built once, before the workers
        cosim.load(_tuning(root, c).base)
    out, logs = {}, {}
    with ProcessPoolExecutor(max_workers=workers) as pool:
        for c in CONTROLLERS:
            logs[c] = search(root, c, pool)
            out[c] = summary(logs[c])
    return {"population": POPULATION, "generations": GENERATIONS, "seed": SEED, "bump_horizon": BUMP_HORIZON,
            "controllers": out}, logs  # fmt: skip


def _rms(j: dict | None) -> str:
    return "—" if j is None else f"{j['paper_rms']:.3f} ({100 * j['compression']:.2f} cm)"


def table(result: dict) -> str:
    """Per controller: the search's size, and paper-road RMS [m/s²] (in brackets the bump's compression)."""
    cs = result["controllers"].values()

    def within(c):
        return f"least with compression ≤ {c} cm", [_frontier(s["frontier"][f"{c}"]) for s in cs]

    stop = 100 * STOP
    rows = {
        "candidates judged (failed)": [f"{s['judged']} ({s['failed']})" for s in cs],
        "its paper-road tuning, where the search starts": [_rms(s["start"]) for s in cs],
        "least paper-road RMS found": [_rms(s["best_paper_rms"]) for s in cs],
        **dict(within(c) for c in sorted(BOUNDS_CM, reverse=True) if c > stop),
        f"least within the bump stop ({stop:g} cm)": [_rms(s["best_feasible"]) for s in cs],
        **dict(within(c) for c in sorted(BOUNDS_CM, reverse=True) if c < stop),
    }
    lines = [
        "| | " + " | ".join(result["controllers"]) + " |",
        "|---" * (len(result["controllers"]) + 1) + "|",
    ]
    return "\n".join(lines + [f"| {label} | " + " | ".join(cells) + " |" for label, cells in rows.items()])


def _frontier(x: float | None) -> str:
    return "—" if x is None else f"{x:.3f}"


def render(text: str, result: dict) -> str:
    return doc_tables.render(text, {"stroke": table(result)}, prefix="")


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    recorded = "--recorded" in argv
    pages = [a for a in argv if a != "--recorded"]
    root = Path.cwd()
    page = Path(pages[0]) if pages else Path("docs") / "tuning.md"
    if recorded:  # the table again from the recorded search (its format changed, not its figures)
        result = json.loads((root / RESULTS).read_text())
    else:
        result, logs = measure(root)
        (root / RESULTS).write_text(json.dumps(result, indent=1) + "\n")
        lines = "".join(json.dumps({"controller": c, **j}) + "\n" for c, js in logs.items() for j in js)
        (root / LOG).write_bytes(gzip.compress(lines.encode(), mtime=0))  # no time stamp: the same bytes
    print(doc_tables.rewrite(page, lambda text: render(text, result)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
