"""The performance table of the README and of docs/performance.md, generated from the recorded benchmark JSON.

    .venv/bin/python benchmarks/tables.py            # rewrite the tables from benchmarks/recorded/*.json
    .venv/bin/python benchmarks/tables.py --record   # first copy benchmarks/results/*.json there

``benchmarks/results/`` holds the last run on this machine (not committed); ``benchmarks/recorded/`` the run
the documentation quotes (committed, with its machine and versions). ``tests/test_docs.py`` checks that
every table is what the recorded JSON renders.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RECORDED = ROOT / "benchmarks" / "recorded"
RESULTS = ROOT / "benchmarks" / "results"
PAGES = (ROOT / "README.md", ROOT / "docs" / "performance.md")
BENCHES = ("bench_master", "bench_scenario")
BLOCK = re.compile(r"(<!-- bench:performance:begin -->\n).*?(<!-- bench:performance:end -->)", re.S)


def load(folder: Path = RECORDED) -> dict:
    return {name: json.loads((folder / f"{name}.json").read_text()) for name in BENCHES}


def _check(ok: bool) -> str:
    return "✓" if ok else "✗"


def table(data: dict) -> str:
    """The Markdown table of the headline figures, each with its target."""
    m, sc = data["bench_master"]["per_step"], data["bench_scenario"]["rows"]
    bm_rows = data["bench_master"]["rows"]
    run, ref = sc["pneucosim run"], sc["pneucosim reference"]
    machine = data["bench_master"]["machine"]
    rows = [
        (
            "`pneucosim run` paper-sine: the simulation (stepping loop)",
            f"{run['simulation_real_time_factor']:.1f}× real time",
            f"≥ 10× (goal 20×) {_check(run['simulation_real_time_factor'] >= 10)}",
        ),
        (
            "`pneucosim run`: the whole command, results written, figures apart",
            f"{run['without_figures_real_time_factor']:.1f}× ({run['without_figures_s']:.2f} s)",
            f"≥ 6× {_check(run['without_figures_real_time_factor'] >= 6)}",
        ),
        ("`pneucosim run`: its five figures", f"{run['figures_s']:.2f} s", ""),
        (
            "`pneucosim reference` paper-sine: the solver",
            f"{ref['simulation_real_time_factor']:.0f}× real time",
            "",
        ),
        (
            "`pneucosim reference`: the whole command, figures apart",
            f"{ref['without_figures_real_time_factor']:.1f}× ({ref['without_figures_s']:.2f} s)",
            f"≥ 5× {_check(ref['without_figures_real_time_factor'] >= 5)}",
        ),
        (
            "model work per macro step (the same models in-process, no FMI)",
            f"{m['model work [us]']:.1f} µs",
            f"≤ FMI floor {_check(m['model work [us]'] <= m['FMI floor [us]'])}",
        ),
        (
            "FMI floor per macro step (the same master on FMUs doing nothing)",
            f"{m['FMI floor [us]']:.1f} µs",
            "",
        ),
        (
            "pneucosim's stepping loop per macro step",
            f"{m['master loop [us]']:.1f} µs = {m['loop / (model work + FMI floor)']:.2f}× (model work + floor)",
            f"≤ 1.25× {_check(m['loop / (model work + FMI floor)'] <= 1.25)}",
        ),
        (
            "the same run with the shipped linear extrapolation, per macro step (whole run)",
            f"{bm_rows['pneucosim master, linear extrapolation (whole run)']['per_step_us']:.1f} µs "
            f"(zero-order hold {bm_rows['pneucosim master (whole run)']['per_step_us']:.1f} µs)",
            "",
        ),
        (
            "libcosim on the same FMUs, per macro step",
            f"{m['libcosim [us]']:.0f} µs = {m['libcosim / pneucosim loop']:.1f}× pneucosim's loop",
            "",
        ),
    ]
    lines = [
        f"Measured {machine['date'][:10]} on {machine['cpus']} cores, CPython {machine['python']}, "
        f"kernels {machine['kernels'].split(' ')[0]}; medians, ratios from one run "
        "(`benchmarks/recorded/`).",
        "",
        "| figure | measured | target |",
        "|---|---|---|",
    ]
    lines += [f"| {a} | {b} | {c} |" for a, b, c in rows]
    return "\n".join(lines) + "\n"


def render(text: str, data: dict) -> str:
    return BLOCK.sub(lambda mt: mt.group(1) + table(data) + mt.group(2), text)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--record", action="store_true", help="copy benchmarks/results/*.json to recorded/ first")
    a = ap.parse_args(argv)
    if a.record:
        RECORDED.mkdir(exist_ok=True)
        for name in BENCHES:
            shutil.copyfile(RESULTS / f"{name}.json", RECORDED / f"{name}.json")
    data = load()
    for page in PAGES:
        text = page.read_text()
        if not BLOCK.search(text):
            print(f"{page}: no <!-- bench:performance:begin/end --> block", file=sys.stderr)
            return 2
        page.write_text(render(text, data))
        print(f"wrote {page.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
