"""The performance table of the README and of docs/performance.md, generated from the recorded benchmark JSON.

    .venv/bin/python benchmarks/tables.py            # rewrite the tables from benchmarks/recorded/*.json
    .venv/bin/python benchmarks/tables.py --record   # first copy benchmarks/results/*.json there
    .venv/bin/python benchmarks/tables.py --record bench_long_run   # only the benchmarks named

``benchmarks/results/`` holds the last run on this machine (not committed); ``benchmarks/recorded/`` the run
the documentation quotes (committed, with its machine and versions). ``tests/docs/test_docs.py`` checks that
every table is what the recorded JSON renders.

``--record`` takes a benchmark's results only where they change a figure the tables show: a run whose
figures round to the recorded ones (only its date, its raw wall times or the kernel library's name differ)
leaves ``recorded/`` and the pages byte for byte as they are. A page is rewritten only when its text changes.
"""

from __future__ import annotations

import argparse
import copy
import json
import re
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RECORDED = ROOT / "benchmarks" / "recorded"
RESULTS = ROOT / "benchmarks" / "results"
PAGES = (ROOT / "README.md", ROOT / "docs" / "performance.md")
BENCHES = ("bench_master", "bench_scenario", "bench_native")
#: benchmarks recorded for the figures they quote in prose (no table): ``--record`` copies one only when named
RECORD_ONLY = ("bench_long_run", "bench_road_set")
BLOCK = re.compile(r"(<!-- bench:performance:begin -->\n).*?(<!-- bench:performance:end -->)", re.S)
NATIVE_BLOCK = re.compile(r"(<!-- bench:native:begin -->\n).*?(<!-- bench:native:end -->)", re.S)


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
    return _markdown(
        f"Measured {machine['date'][:10]} on {machine['cpus']} cores, CPython {machine['python']}, "
        f"kernels {machine['kernels'].split(' ')[0]}; medians, ratios from one run "
        "(`benchmarks/recorded/`).",
        rows,
    )


def _markdown(intro: str, rows: list) -> str:
    """``intro``, then the rows as a figure / measured / target table."""
    lines = [intro, "", "| figure | measured | target |", "|---|---|---|"]
    lines += [f"| {a} | {b} | {c} |" for a, b, c in rows]
    return "\n".join(lines) + "\n"


def native_table(data: dict) -> str:
    """The native FMUs against the pythonfmu ones (benchmarks/bench_native.py), one run."""
    b = data["bench_native"]
    us, rtf, r, m = b["us_per_step"], b["real_time_factor"], b["ratios"], b["machine"]
    rows = [
        (
            "paper loop on native FMUs",
            f"{us['native loop']:.1f} µs ({rtf['native loop']:.0f}× real time)",
            "",
        ),
        (
            "paper loop on pythonfmu FMUs",
            f"{us['pythonfmu loop']:.1f} µs ({rtf['pythonfmu loop']:.1f}× real time)",
            "",
        ),
        (
            "pythonfmu loop / native loop",
            f"{r['pythonfmu loop / native loop']:.2f}×",
            f"≥ 3× {_check(r['pythonfmu loop / native loop'] >= 3)}",
        ),
        ("FMI floor, native FMUs that compute nothing", f"{us['native FMI floor']:.1f} µs", ""),
        ("FMI floor, pythonfmu FMUs that compute nothing", f"{us['pythonfmu FMI floor']:.1f} µs", ""),
        (
            "native loop / native FMI floor",
            f"{r['native loop / native FMI floor']:.2f}×",
            f"≤ 1.3× {_check(r['native loop / native FMI floor'] <= 1.3)}",
        ),
        (
            "libcosim on the native FMUs, whole run with loading / pneucosim's loop",
            f"{r['libcosim / master, native FMUs']:.2f}×",
            "",
        ),
    ]
    return _markdown(
        f"Measured {m['date'][:10]} on {m['cpus']} cores, CPython {m['python']}; per macro step (h = 1 ms, "
        f"{b['stop_time']:g} s, zero-order hold), medians of {b['repeats']} interleaved runs, ratios from that run "
        "(`benchmarks/bench_native.py`).",
        rows,
    )


def figures(data: dict) -> tuple[str, str]:
    """What the pages quote from ``data``, the dates of measurement aside: two runs that give the same
    figures are the same result."""
    data = copy.deepcopy(data)
    for bench in data.values():
        if isinstance(bench.get("machine"), dict):
            bench["machine"]["date"] = ""
    return table(data), native_table(data)


def long_run_figures(data: dict) -> dict:
    """What ``bench_long_run`` quotes: each command's peak [MiB] per stop time and their ratio, rounded."""
    return {
        "peaks": {c: {s: round(r["peak_rss_mib"]) for s, r in by.items()} for c, by in data["rows"].items()},
        "ratios": {c: round(r, 2) for c, r in data["peak_ratio"].items()},
        "scenario": data.get("scenario"),
    }


def _all_but_the_machine(data: dict) -> dict:
    """What a benchmark without a figure function of its own quotes: everything but the machine's facts."""
    return {k: v for k, v in data.items() if k != "machine"}


#: a ``RECORD_ONLY`` benchmark's quoted figures, where they are not all of its JSON but the machine
QUOTED = {"bench_long_run": long_run_figures}


def record_only(name: str, results: Path = RESULTS, recorded: Path = RECORDED) -> bool:
    """Copy ``RECORD_ONLY`` benchmark ``name`` from ``results`` to ``recorded`` where its quoted figures
    changed (or nothing is recorded yet); whether it copied. ``FileNotFoundError`` names a missing result."""
    new = json.loads((results / f"{name}.json").read_text())
    try:
        old = json.loads((recorded / f"{name}.json").read_text())
    except FileNotFoundError:
        old = None
    quoted = QUOTED.get(name, _all_but_the_machine)
    if old is not None and quoted(old) == quoted(new):
        return False
    recorded.mkdir(exist_ok=True)
    shutil.copyfile(results / f"{name}.json", recorded / f"{name}.json")
    return True


def record(results: Path = RESULTS, recorded: Path = RECORDED, names=BENCHES) -> list[str]:
    """Copy each benchmark of ``names`` (of ``BENCHES``) from ``results`` to ``recorded`` where it changes the
    figures (or nothing is recorded yet); the names of those copied. ``FileNotFoundError`` names a missing
    result."""
    recorded.mkdir(exist_ok=True)
    current = {}
    for name in BENCHES:
        try:
            current[name] = json.loads((recorded / f"{name}.json").read_text())
        except FileNotFoundError:
            current[name] = None
    copied = []
    for name in (n for n in BENCHES if n in names):
        new = json.loads((results / f"{name}.json").read_text())
        trial = {**current, name: new}
        if current[name] is None or None in trial.values() or figures(trial) != figures(current):
            shutil.copyfile(results / f"{name}.json", recorded / f"{name}.json")
            current[name] = new
            copied.append(name)
    return copied


def render(text: str, data: dict) -> str:
    text = BLOCK.sub(lambda mt: mt.group(1) + table(data) + mt.group(2), text)
    return NATIVE_BLOCK.sub(lambda mt: mt.group(1) + native_table(data) + mt.group(2), text)


def render_readme(text: str, data: dict) -> str:
    """The README's blocks: the native table without its two floor rows (docs/performance.md has them)."""
    text = BLOCK.sub(lambda mt: mt.group(1) + table(data) + mt.group(2), text)
    short = (
        "\n".join(line for line in native_table(data).splitlines() if "compute nothing" not in line) + "\n"
    )
    return NATIVE_BLOCK.sub(lambda mt: mt.group(1) + short + mt.group(2), text)


def render_page(page: Path, text: str, data: dict) -> str:
    return (render_readme if page.name == "README.md" else render)(text, data)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--record",
        nargs="*",
        metavar="NAME",
        help="copy benchmarks/results/*.json to recorded/ first (only the benchmarks NAME, where given: "
        f"{', '.join(BENCHES + RECORD_ONLY)})",
    )
    a = ap.parse_args(argv)
    unknown = sorted(set(a.record or ()) - set(BENCHES + RECORD_ONLY))
    if unknown:
        print(f"tables.py --record: unknown benchmark {', '.join(unknown)}", file=sys.stderr)
        return 2
    only = [n for n in a.record or () if n in RECORD_ONLY]
    for name in only:
        try:
            copied = record_only(name)
        except FileNotFoundError as exc:
            print(f"tables.py --record: no result {exc.filename}: run the benchmark first", file=sys.stderr)
            return 2
        print(f"{'recorded' if copied else 'unchanged (same figures)'}: benchmarks/recorded/{name}.json")
    tables = [n for n in BENCHES if n in a.record] if a.record else list(BENCHES)
    if a.record is not None and tables:
        try:
            copied = record(names=tables)
        except FileNotFoundError as exc:
            print(f"tables.py --record: no result {exc.filename}: run the benchmark first", file=sys.stderr)
            return 2
        for name in tables:
            print(
                f"{'recorded' if name in copied else 'unchanged (same figures)'}: benchmarks/recorded/{name}.json"
            )
    data = load()
    for page in PAGES:
        text = page.read_text()
        if not BLOCK.search(text):
            print(f"{page}: no <!-- bench:performance:begin/end --> block", file=sys.stderr)
            return 2
        new = render_page(page, text, data)
        if new != text:
            page.write_text(new)
        print(f"{'wrote' if new != text else 'unchanged'} {page.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
