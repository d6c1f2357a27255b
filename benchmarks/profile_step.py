"""Where a macro step's time goes: cProfile of the paper scenario's co-simulation, summarised per layer
(each FMU's model work, the FMU wrapper plumbing, the master's own Python, and the rest: FMI calls through
ctypes into pythonfmu's C++ and back).

    .venv/bin/python benchmarks/profile_step.py [--stop 2]
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from pneucosim.orchestrator.studies import cosim  # noqa: E402

from benchmarks.common import machine, write  # noqa: E402

LAYERS = {
    "controller model (controller/)": ("/controller/",),
    "plant model and the RK4 integrator (fmus/models/plant.py, integrators.py; RK4 of both)": (
        "/fmus/models/plant.py",
        "/fmus/numerics/integrators.py",
    ),
    "valve and road models": ("/fmus/models/valve.py", "/fmus/models/road.py"),
    "FMU wrappers (slavebase, *_fmu.py, pythonfmu)": ("/fmus/wrappers/slavebase.py", "_fmu.py", "pythonfmu"),
    "master (orchestrator/)": ("/orchestrator/",),
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop", type=float, default=2.0)
    a = ap.parse_args(argv)
    sc = cosim.load(ROOT / "scenarios" / "paper-sine.toml").with_changes(stop_time=a.stop, step=1e-3)
    cosim.simulate(sc)  # warm up: FMUs built, modules imported
    prof = cProfile.Profile()
    prof.enable()
    result = cosim.simulate(sc)
    prof.disable()
    stats = pstats.Stats(prof).stats
    total = sum(v[2] for v in stats.values())  # tottime of every function
    layers = {k: 0.0 for k in LAYERS}
    rest = 0.0
    for (file, _, _), v in stats.items():
        for name, keys in LAYERS.items():
            if any(key in file for key in keys):
                layers[name] += v[2]
                break
        else:
            rest += v[2]
    layers["FMI calls, ctypes and the rest"] = rest
    steps = sc.n_steps
    print(f"profile of {steps} steps (cProfile adds overhead; shares are what count):")
    rows = {}
    for name, t in sorted(layers.items(), key=lambda kv: -kv[1]):
        rows[name] = {"seconds": t, "share": t / total, "us_per_step": 1e6 * t / steps}
        print(f"  {name:<48} {100 * t / total:5.1f} %  {1e6 * t / steps:7.1f} us/step")
    write(
        "profile_step",
        {"machine": machine(), "steps": steps, "wall_s": result.metadata["run"]["wall_time"], "layers": rows},
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
