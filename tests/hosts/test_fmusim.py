"""fmusim, the Modelica Association's reference FMI importer, runs ``pneucosim export-fmu`` of the paper loop
with no Python in its process and gives ``pneucosim run``'s numbers.

fmusim is in no package registry (Reference-FMUs shipped it up to tag v0.0.39), so CI cannot install it: the
test runs where it is built by hand, from ``PNEUCOSIM_FMUSIM`` (the binary) or ``fmusim`` on ``PATH``, and is
skipped elsewhere (docs/using-the-fmus.md says how it was built)."""

from __future__ import annotations

import csv
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from pneucosim.orchestrator.cli import main

from tests.wrappers.test_native_fmus import _native_scenario

pytestmark = pytest.mark.integration
ROOT = Path(__file__).resolve().parents[2]
HORIZON = 2.0


@pytest.fixture
def fmusim() -> str:
    given = os.environ.get("PNEUCOSIM_FMUSIM")
    if given:
        if not (os.path.isfile(given) and os.access(given, os.X_OK)):
            pytest.fail(f"PNEUCOSIM_FMUSIM={given!r} is not an executable file")
        return given
    found = shutil.which("fmusim")
    if found is None:
        pytest.skip(
            "fmusim is not installed: set PNEUCOSIM_FMUSIM to its binary or put fmusim on PATH "
            "(Reference-FMUs v0.0.39, built by hand: docs/using-the-fmus.md)"
        )
    return found


def _csv(path: Path) -> dict[str, list[str]]:
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    return {name: [r[i] for r in rows[1:]] for i, name in enumerate(rows[0])}


def _digits(text: str) -> int:
    """Significant digits of a printed number (``-1.25e-05``: 3)."""
    return len(text.lstrip("-").split("e")[0].replace(".", "").lstrip("0")) or 1


@pytest.mark.skipif(sys.platform != "linux", reason="LD_DEBUG=libs (glibc) shows what the process loads")
def test_fmusim_runs_the_exported_loop_without_python_as_pneucosim_run_does(fmusim, tmp_path):
    """The paper loop with zero-order hold and ``time = "products"`` (as the container counts), 2 s at 1 ms:
    ``export-fmu`` run by ``fmusim --interface-type cs`` against ``pneucosim run`` of the same scenario.

    fmusim prints ``%.16g``, which not every double survives, so each of its values must be exactly the
    text ``%.16g`` makes of ``pneucosim run``'s double: the same bits wherever 16 digits name one double
    (more than half of them here), the same 16 digits elsewhere. A build that prints 17 digits is held to the
    same bits everywhere. Every column the two files share is compared, the time included. The process,
    under ``LD_DEBUG=libs``, loads the container and the four native FMUs and no Python library."""
    text = _native_scenario(ROOT / "scenarios" / "paper-sine.toml", tmp_path).read_text()
    for old, new in [
        ('extrapolation = "linear"', 'extrapolation = "zoh"\ntime = "products"'),
        ("stop_time = 10.0", f"stop_time = {HORIZON}"),
    ]:
        assert old in text, old
        text = text.replace(old, new)
    scenario = tmp_path / "paper-sine-zoh.toml"
    scenario.write_text(text)
    assert main(["export-fmu", str(scenario), "--out", str(tmp_path / "loop.fmu")]) == 0
    assert main(["run", str(scenario), "--out", str(tmp_path / "run"), "--quiet"]) == 0

    command = [fmusim, "--interface-type", "cs", "--output-interval", "0.001", "--stop-time", str(HORIZON)]
    command += ["--output-file", "out.csv", "loop.fmu"]
    env = {**os.environ, "LD_DEBUG": "libs"}
    proc = subprocess.run(command, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    loaded = [
        line.split("calling init:")[1].strip() for line in proc.stderr.splitlines() if "calling init:" in line
    ]
    names = {Path(p).name for p in loaded}
    assert {"loop.so", "RoadProfile.so", "PneumaticQuarterCar.so", "AdaptiveFuzzyController.so",
            "ProportionalValve.so"} <= names, sorted(names)  # fmt: skip
    assert not [p for p in loaded if "libpython" in Path(p).name], loaded

    theirs, ours = _csv(tmp_path / "out.csv"), _csv(tmp_path / "run" / "results.csv")
    shared = [name for name in ours if name in theirs]
    assert len(shared) == len(ours) and len(ours["time"]) == round(HORIZON / 1e-3) + 1, shared
    precision = 17 if max(_digits(v) for name in shared for v in theirs[name]) > 16 else 16
    for name in shared:
        want = [format(float(v), f".{precision}g") for v in ours[name]]
        assert theirs[name] == want, name
