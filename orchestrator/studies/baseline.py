"""The committed regression baseline: the paper scenario's reference trajectory, downsampled, and metrics.

Refresh it on purpose (after a change that is meant to move the physics) with ``make baseline``, i.e.
``pneucosim reference scenarios/paper-sine.toml --baseline tests/data``, and commit the diff with a reason.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

#: signals kept in the baseline, and the sampling period [s]
SIGNALS = ("plant.z_s", "plant.zddot_s", "plant.P", "controller.u")
PERIOD = 0.01


def write(result, metrics: dict, folder: Path) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    t = result.signals["time"]
    every = max(1, round(PERIOD / (t[1] - t[0])))
    name = result.scenario.name
    csv = folder / f"{name}-reference.csv"
    rows = zip(*([t[::every]] + [result.signals[s][::every] for s in SIGNALS]))
    with open(csv, "w") as f:
        f.write(",".join(['"time"'] + [f'"{s}"' for s in SIGNALS]) + "\n")
        for r in rows:
            f.write(",".join(repr(float(v)) for v in r) + "\n")
    js = folder / f"{name}-reference-metrics.json"
    js.write_text(
        json.dumps({"metrics": metrics, "reference": result.metadata["reference"]}, indent=2, sort_keys=True)
        + "\n"
    )
    return [csv, js]


def read(folder: Path, name: str) -> tuple[dict, dict]:
    from fmpy.util import read_csv

    data = read_csv(folder / f"{name}-reference.csv")
    signals = {n: np.asarray(data[n]) for n in data.dtype.names}
    meta = json.loads((folder / f"{name}-reference-metrics.json").read_text())
    return signals, meta
