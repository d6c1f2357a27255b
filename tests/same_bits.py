"""The digests of every recorded output, computed in one process: ``python -m tests.same_bits OUT``.

Prints one JSON object: the sha256 of ``results.csv`` of ``pneucosim run`` for every shipped scenario, of
the shipped sweep's ``sweep.csv`` (its ``wall_time`` column left out) and of a short tuning's log (its wall
times and code hashes left out). ``tests/studies/test_same_bits.py`` runs it with CPU kernels forced through the environment
(OpenBLAS core types, numpy's SIMD features, glibc's hardware capabilities) and compares with
``tests/data/recorded-outputs.json``.
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import io
import json
import os
import platform
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = sorted(p for p in (ROOT / "scenarios").glob("*.toml") if not p.name.startswith("sweep-"))
SWEEP = ROOT / "scenarios" / "sweep-mass-road.toml"
PAPER = ROOT / "scenarios" / "paper-sine.toml"
#: the short tuning whose log is recorded: one generation of a 2-parameter search on 0.2 s of paper-sine
TUNE_ARGS = ("--params", "k1,omegaG", "--budget", "8", "--workers", "1", "--seed", "1")


RECORDED = ROOT / "tests" / "data" / "recorded-outputs.json"


def recorded() -> dict:
    return json.loads(RECORDED.read_text())


def _cpu_flags() -> set[str]:
    try:
        with open("/proc/cpuinfo") as f:
            line = next((x for x in f if x.startswith("flags")), "")
    except OSError:
        return set()
    return set(line.split(":", 1)[-1].split())


def platform_gap() -> str | None:
    """Why this platform cannot reproduce the recorded digests, or None where it can.

    The one dependency that really differs is the C library's libm (``exp``, ``log``, ``pow``, ``sin``,
    ``cos``): glibc 2.36 uses its FMA variants on CPUs with AVX2 and FMA, and those round a few arguments in a
    thousand differently from its other variants (docs/verification.md). CPU kernels of OpenBLAS and numpy
    do not count: ``tests/studies/test_same_bits.py`` forces them and the digests hold.
    """
    want = recorded()["platform"]
    here = {"machine": platform.machine(), "system": platform.system(), "libc": list(platform.libc_ver())}
    for key in ("machine", "system", "libc"):
        if here[key] != want[key]:
            return f"{key} is {here[key]!r}, the digests were recorded on {want[key]!r}"
    missing = [f for f in want["cpu_flags"] if f not in _cpu_flags()]
    if missing:
        return f"this CPU lacks {missing}: glibc's libm runs its non-FMA variants here"
    tunables = os.environ.get("GLIBC_TUNABLES", "")
    if any(f"-{f.upper()}" in tunables for f in want["cpu_flags"]):
        return f"GLIBC_TUNABLES={tunables!r} turns glibc's FMA variants off"
    return None


def sweep_digest(path: Path) -> str:
    """sha256 of ``sweep.csv`` without its ``wall_time`` column (the only one that varies run to run)."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    i = rows[0].index("wall_time")
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    for r in rows:
        writer.writerow(r[:i] + r[i + 1 :])
    return hashlib.sha256(out.getvalue().encode()).hexdigest()


#: what a tuning's log holds beside its results: wall times, and the hash of the code and FMUs that ran
#: (``context``, and the case ids made from it), which changes with any edit of the sources
_NOT_RESULTS = ("wall_time", "context", "case")


def tuning_digest(path: Path) -> str:
    """sha256 of ``evaluations.jsonl`` in the file's order, without its wall times and code hashes."""
    h = hashlib.sha256()
    for line in path.read_text().splitlines():
        row = {k: v for k, v in json.loads(line).items() if k not in _NOT_RESULTS}
        h.update(json.dumps(row, sort_keys=True).encode() + b"\n")
    return h.hexdigest()


def short_base(folder: Path) -> Path:
    """paper-sine cut to 0.2 s, its system file named by absolute path."""
    text = PAPER.read_text().replace(
        'system = "paper-loop.ssd"', f'system = "{(ROOT / "scenarios" / "paper-loop.ssd").as_posix()}"'
    )
    path = folder / "short.toml"
    path.write_text(text.replace("stop_time = 10.0", "stop_time = 0.2"))
    return path


def digests(out: Path, *, only: str = "all") -> dict:
    """Run what ``only`` names (``all``, ``scenarios``, ``sweep`` or ``tune``) into ``out``; the digests."""
    from pneucosim.orchestrator.cli import main

    out.mkdir(parents=True, exist_ok=True)
    result: dict = {}

    def call(args):
        with contextlib.redirect_stdout(io.StringIO()):
            rc = main(args)
        if rc != 0:
            raise SystemExit(f"pneucosim {' '.join(args)} exited {rc}")

    if only in ("all", "scenarios"):
        result["results_csv_sha256"] = {}
        for sc in SHIPPED:
            call(["run", str(sc), "--out", str(out / sc.stem), "--quiet"])
            digest = hashlib.sha256((out / sc.stem / "results.csv").read_bytes()).hexdigest()
            result["results_csv_sha256"][sc.stem] = digest
    if only in ("all", "sweep"):
        call(["sweep", str(SWEEP), "--out", str(out / "sweep"), "--workers", "2", "--quiet"])
        result["sweep_csv_sha256_without_wall_time"] = {SWEEP.stem: sweep_digest(out / "sweep" / "sweep.csv")}
    if only in ("all", "tune"):
        call(["tune", str(short_base(out)), *TUNE_ARGS, "--out", str(out / "tune"), "--quiet"])
        result["tuning_log_sha256_without_wall_time"] = {
            "paper-sine-0.2s": tuning_digest(out / "tune" / "evaluations.jsonl")
        }
    return result


if __name__ == "__main__":
    print(json.dumps(digests(Path(sys.argv[1]), only=sys.argv[2] if len(sys.argv) > 2 else "all")))
    # leave as the command line does (orchestrator/cli/main.py entry): without the interpreter's shutdown, which in
    # about 1 of 20 such long processes (every scenario, a sweep and a tuning in one) still aborted after the
    # digests were out ("corrupted double-linked list"; not reproduced in 14 more, cause not found)
    sys.stdout.flush()
    os._exit(0)
