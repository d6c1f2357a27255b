"""Co-simulation against the monolithic reference for every shipped scenario, as shipped.

    python -m pneucosim.orchestrator.studies.agreement [docs/results.md]      # from the repository root

runs each ``scenarios/*.toml`` (sweeps apart) once as a co-simulation with its own master configuration and
once as the reference, and rewrites the ``<!-- agreement:begin -->`` ... ``<!-- agreement:end -->`` block of
the page (default ``docs/results.md``) with their RMS body acceleration and the difference; a test checks
the block is current. The reasons for the flagged rows are the page's prose, next to the block.
"""

from __future__ import annotations

import re
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from . import cosim, metrics, reference
from .compare import AGREEMENT_LIMIT
from .doc_tables import rewrite

BLOCK = re.compile(r"(<!-- agreement:begin -->\n).*?(<!-- agreement:end -->)", re.S)


def shipped(root: Path) -> list[Path]:
    return sorted(p for p in (root / "scenarios").glob("*.toml") if not p.name.startswith("sweep-"))


def measure(path: Path) -> dict:
    """One scenario: its master configuration, co-simulation and reference RMS body acceleration."""
    sc = cosim.load(path)
    co, ref = cosim.simulate(sc), reference.simulate(sc)
    inputs = co.metadata["master"].get("inputs", {})
    held = sorted(k for k, v in inputs.items() if v == "zoh" and sc.extrapolation != "zoh")
    row = {"scenario": path.stem, "step": sc.step, "extrapolation": sc.extrapolation, "held": held}
    for key, r in (("cosim", co), ("reference", ref)):
        row[key] = metrics.compute(r.signals)["rms_acceleration"]
        row[f"{key}_complete"] = r.complete
    return row


def table(rows: list[dict]) -> str:
    lines = [
        "| scenario | master | reference [m/s²] | co-simulation [m/s²] | co-simulation vs reference |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        d = 100.0 * (r["cosim"] / r["reference"] - 1.0)
        cell = f"**{d:+.1f} %**" if abs(d) > AGREEMENT_LIMIT else f"{d:+.1f} %"
        stopped = [k for k in ("cosim", "reference") if not r[f"{k}_complete"]]
        if stopped:
            cell += " (" + " and ".join(
                {"cosim": "co-simulation", "reference": "reference"}[k] for k in stopped
            )
            cell += " stopped early)"
        master = f"h = {r['step'] * 1e3:g} ms, {r['extrapolation']}"
        master += "".join(f", {name} held" for name in r.get("held", ()))
        lines.append(f"| {r['scenario']} | {master} | {r['reference']:.3f} | {r['cosim']:.3f} | {cell} |")
    return "\n".join(lines)


def render(text: str, rows: list[dict]) -> str:
    if not BLOCK.search(text):
        raise ValueError("no <!-- agreement:begin --> ... <!-- agreement:end --> block")
    return BLOCK.sub(lambda m: m.group(1) + table(rows) + "\n" + m.group(2), text)


def measure_all(root: Path, workers: int = 2) -> list[dict]:
    with ProcessPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(measure, shipped(root)))


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    page = Path(argv[0]) if argv else Path("docs") / "results.md"
    print(rewrite(page, lambda text: render(text, measure_all(Path.cwd()))))
    return 0


if __name__ == "__main__":
    sys.exit(main())
