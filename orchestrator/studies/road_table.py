"""The shipped controllers on the road set, beside the passive car: each case judged as a road-set tuning
judges it (``tune_score.judge``: the case's run, its RMS body acceleration, physical-limit events and the
share of the run with the ``theta_G`` guard on). The columns are the tunings of the paper road, the same
with the end-stop supervisor, and the tunings of the road set (``scenarios/tunings/results/roads-*-tuned.toml``).

    python -m pneucosim.orchestrator.studies.road_table [docs/tuning.md]      # from the repository root

rewrites the page's ``<!-- road-set:begin -->`` ... ``<!-- road-set:end -->`` block (about 2.5 minutes on 2
cores); a test recomputes one row of it.
"""

from __future__ import annotations

import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from . import cosim, doc_tables, tune_cases
from .limits import KINDS, SHORT
from .tune import Tuning
from .tune_score import bind, judge

BLOCK = doc_tables.block("road-set", prefix="")
#: the guard's share of the run a tuning allows (``Tuning.max_guard_fraction``'s default): above it, in bold
MAX_GUARD = Tuning.max_guard_fraction
ROAD_SET = Path("scenarios") / "tunings" / "road-set.toml"
#: the end-stop supervisor (``controller/endstop.py``) of the "end stop" columns: the bump side from 3 cm
#: predicted compression, the horizon and gain its defaults. The proposed controller's paper road stays
#: below it, so its paper-road runs are those without it, to the bit (tests/studies/test_endstop.py)
ENDSTOP = {"endstop_bump": 0.03}
#: column -> the scenario whose controller it runs and the values bound to it (None: passive, on the first
#: one's roads)
CONTROLLERS = {
    "passive": ("paper-sine-tuned.toml", None),
    "proposed, tuned on paper-sine": ("paper-sine-tuned.toml", {}),
    "fair LQR, tuned on paper-sine": ("paper-sine-lqr-tuned.toml", {}),
    "proposed, tuned on paper-sine, end stop": ("paper-sine-tuned.toml", ENDSTOP),
    "fair LQR, tuned on paper-sine, end stop": ("paper-sine-lqr-tuned.toml", ENDSTOP),
    "proposed, tuned on the road set": ("tunings/results/roads-proposed-tuned.toml", {}),
    "fair LQR, tuned on the road set": ("tunings/results/roads-lqr-tuned.toml", {}),
}


def cases(root: Path, road_set: Path = ROAD_SET) -> list[tuple[str, tune_cases.Case]]:
    """``(set, case)`` of the road set file, its cases first, then the held-out ones."""
    problems: list = []
    found, held = tune_cases.read({"road_set": road_set.name}, root / road_set.parent, None, problems)
    if problems:
        raise ValueError("; ".join(problems))
    return [("case", c) for c in found] + [("held_out", c) for c in held]


def measure(root: Path, column: str, case: tune_cases.Case) -> dict:
    """One controller on one case: ``judge``'s metrics."""
    base_name, values = CONTROLLERS[column]
    base = cosim.load(root / "scenarios" / base_name, build=False)
    t = Tuning(base.path, ())
    sc = case.scenario(base)
    sc = bind(t, sc, values) if values is not None else bind(t, sc, {}, passive=True)
    adapts = sc.parameters.get("controller", {}).get("variant", "proposed") == "proposed"
    return judge(t, sc, case.run == "reference", adapts, limits=True)


def _measure(job):
    return measure(*job)


def measure_all(root: Path, workers: int = 2, only=None) -> dict:
    """``{(set, case name): {column: metrics}}`` over the road set (``only``: these case names)."""
    jobs = [(s, c, col) for s, c in cases(root) if only is None or c.name in only for col in CONTROLLERS]
    cosim.load(root / "scenarios" / "paper-sine-tuned.toml")  # the FMUs built once, before the workers
    with ProcessPoolExecutor(max_workers=workers) as pool:
        results = list(pool.map(_measure, [(root, col, c) for _, c, col in jobs]))
    out: dict = {}
    for (s, c, col), m in zip(jobs, results):
        out.setdefault((s, c.name), {})[col] = m
    return out


def events(m: dict, passive: dict) -> str:
    """The limit events of a run, those the passive car has none of in bold."""
    found = []
    for e, key, _ in KINDS:
        if m.get(key):
            text = f"{SHORT[e]} {m[key]}"
            found.append(text if passive.get(key) else f"**{text}**")
    return ", ".join(found)


def row(name: str, set_: str, ms: dict) -> str:
    passive = ms["passive"]
    cells = [f"{name}{' (held out)' if set_ == 'held_out' else ''}"]
    for col in CONTROLLERS:
        m = ms[col]
        if not m["complete"]:
            cells.append("failed")
            continue
        text = f"{m['rms_acceleration']:.3f}"
        if col != "passive":
            q = m["rms_acceleration"] / passive["rms_acceleration"]
            text += f" ({q:.2f}×)" if q <= 1.0 else f" (**{q:.2f}×**)"
        ev = events(m, passive)
        if m.get("guard_fraction"):  # the theta_G guard, of the controller that adapts it
            g = f"guard {100 * m['guard_fraction']:.0f} %"
            ev = ", ".join(filter(None, (ev, g if m["guard_fraction"] <= MAX_GUARD else f"**{g}**")))
        cells.append(text + (f"; {ev}" if ev else ""))
    return "| " + " | ".join(cells) + " |"


def table(rows: dict) -> str:
    lines = ["| case | " + " | ".join(CONTROLLERS) + " |", "|---" * (len(CONTROLLERS) + 1) + "|"]
    lines += [row(name, s, ms) for (s, name), ms in rows.items()]
    return "\n".join(lines)


def render(text: str, rows: dict) -> str:
    return doc_tables.render(text, {"road-set": table(rows)}, prefix="")


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    page = Path(argv[0]) if argv else Path("docs") / "tuning.md"
    print(doc_tables.rewrite(page, lambda text: render(text, measure_all(Path.cwd()))))
    return 0


if __name__ == "__main__":
    sys.exit(main())
