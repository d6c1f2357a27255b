"""The committed regression baseline: the paper scenario's reference trajectory, downsampled, and metrics.

Refresh it on purpose (after a change that is meant to move the physics) with ``make baseline``, i.e.
``pneucosim reference scenarios/paper-sine.toml --baseline tests/data``, and commit the diff with a reason.
The files hold results only: the wall times stay in the run folder's ``metadata.json``, and a file whose
content is unchanged is not rewritten, so a refresh that moved nothing leaves no diff.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np

#: signals kept in the baseline, and the sampling period [s]
SIGNALS = ("plant.z_s", "plant.zddot_s", "plant.P", "controller.u")
PERIOD = 0.01
#: what the reference's metadata says that is not a result: it varies from run to run
NOT_RESULTS = ("wall_time",)


def write(result, metrics: dict, folder: Path) -> list[Path]:
    """Write the baseline of ``result`` into ``folder``; the files whose content changed (the others are
    left as they are, byte for byte and untouched)."""
    folder.mkdir(parents=True, exist_ok=True)
    t = result.signals["time"]
    every = max(1, round(PERIOD / (t[1] - t[0])))
    name = result.scenario.name
    rows = zip(*([t[::every]] + [result.signals[s][::every] for s in SIGNALS]))
    lines = [",".join(['"time"'] + [f'"{s}"' for s in SIGNALS])]
    lines += [",".join(repr(float(v)) for v in r) for r in rows]
    reference = {k: v for k, v in result.metadata["reference"].items() if k not in NOT_RESULTS}
    content = {
        folder / f"{name}-reference.csv": "\n".join(lines) + "\n",
        folder / f"{name}-reference-metrics.json": json.dumps(
            {"metrics": metrics, "reference": reference}, indent=2, sort_keys=True
        )
        + "\n",
    }
    return [path for path, text in content.items() if _write_if_changed(path, text.encode())]


def _write_if_changed(path: Path, data: bytes) -> bool:
    """Write ``data`` to ``path`` (atomically) unless it holds them already; whether it wrote."""
    try:
        if path.read_bytes() == data:
            return False
    except OSError:
        pass
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}-", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
    return True


def read(folder: Path, name: str) -> tuple[dict, dict]:
    from fmpy.util import read_csv  # lazy: fmpy (80 ms) only where a baseline is read back, not written

    data = read_csv(folder / f"{name}-reference.csv")
    signals = {n: np.asarray(data[n]) for n in data.dtype.names}
    meta = json.loads((folder / f"{name}-reference-metrics.json").read_text())
    return signals, meta
