"""Does every process that ran the pythonfmu FMUs exit cleanly? Counts, not times: ``--processes`` clean-host
processes (fmpy only, ``python -I -X dev``) that instantiate each FMU many times and leave through the
interpreter's normal shutdown; ``--bench`` runs of ``bench_master.py --repeats 2 --stop 0.5`` in the
project venv (where the abort at exit was first seen); and ``--api`` scripts that call ``pneucosim.run``
``--api-runs`` times (0.05 s of paper-sine-tuned each, four instances a run) and end as a user's script
does (engine/pythonfmu_state.py: the abort such a script met now and then). Prints the exit statuses and
writes JSON.

    .venv/bin/python benchmarks/exit_soak.py [--processes 100] [--bench 50] [--api 20 --api-runs 60]
"""

from __future__ import annotations

import argparse
import collections
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from pneucosim.fmus.wrappers import builder  # noqa: E402

from benchmarks.common import machine, write  # noqa: E402
from tests import clean_host  # noqa: E402

#: a user's script: many runs in one process, then the interpreter's normal shutdown
API_SCRIPT = """
import pneucosim
for _ in range({runs}):
    pneucosim.run({scenario!r}, stop_time=0.05)
"""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--processes", type=int, default=100)
    ap.add_argument("--bench", type=int, default=50)
    ap.add_argument("--api", type=int, default=20)
    ap.add_argument("--api-runs", type=int, default=60)
    args = ap.parse_args(argv)
    fmus, _ = builder.ensure_built()
    host = clean_host.make("fmpy", ("fmpy", "numpy"))
    statuses, bench, api, failures = collections.Counter(), collections.Counter(), collections.Counter(), []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        request = tmp / "request.json"
        request.write_text(json.dumps({"fmus": [[m, str(p)] for m, p in fmus.items()], "n": 6}))
        for _ in range(args.processes):
            proc = host.python_run(
                ["-X", "dev", str(clean_host.SCRIPT), "instances", str(request), str(tmp / "r.json")], cwd=tmp
            )
            clean = proc.returncode == 0 and not proc.stderr.strip()
            statuses[proc.returncode if clean else f"{proc.returncode} (stderr)"] += 1
            if not clean:
                failures.append(proc.stderr[-500:])
        for _ in range(args.bench):
            proc = subprocess.run(
                [sys.executable, str(ROOT / "benchmarks" / "bench_master.py"), "--repeats", "2", "--stop", "0.5"],
                capture_output=True, text=True, cwd=tmp,
            )  # fmt: skip
            bench[proc.returncode] += 1
            if proc.returncode != 0:
                failures.append(proc.stderr[-500:])
        script = API_SCRIPT.format(
            scenario=str(ROOT / "scenarios" / "paper-sine-tuned.toml"), runs=args.api_runs
        )
        for _ in range(args.api):
            proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=tmp)
            api[proc.returncode] += 1
            if proc.returncode != 0:
                failures.append(proc.stderr[-500:])
    print(f"clean-host processes under -X dev, exit statuses: {dict(statuses)} of {args.processes}")
    print(f"bench_master runs, exit statuses: {dict(bench)} of {args.bench}")
    print(f"scripts of {args.api_runs} pneucosim.run calls, exit statuses: {dict(api)} of {args.api}")
    for f in failures[:3]:
        print("---\n" + f)
    path = write(
        "exit_soak",
        {
            "machine": machine(),
            "clean_host_processes": {str(k): v for k, v in statuses.items()},
            "bench_master_runs": {str(k): v for k, v in bench.items()},
            "api_scripts": {str(k): v for k, v in api.items()},
            "api_runs_per_script": args.api_runs,
            "failures": failures,
        },
    )
    print(f"wrote {path}")
    return 0 if not failures else 1


if __name__ == "__main__":
    sys.exit(main())
