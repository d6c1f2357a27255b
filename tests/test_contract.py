"""Property tests of the command-line contract, not of the parsers: hypothesis draws whole command lines
(arguments and files together, output folders in every state), and real runs get signals at seeded random
moments. Each case asserts the exit-code contract (0, 1, 2 or 128 + n; never a traceback) and the folder
invariant (a folder is complete or marked, holds nothing of another run, and no folder pneucosim did not
write is touched)."""

from __future__ import annotations

import concurrent.futures
import contextlib
import io
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pneucosim.orchestrator.cli import main
from pneucosim.orchestrator.engine.runfolder import LOCK

pytestmark = pytest.mark.integration
ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "scenarios" / "paper-sine.toml"
SYSTEM = ROOT / "scenarios" / "paper-loop.ssd"
SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def _scenario(folder: Path, stop: float) -> Path:
    text = PAPER.read_text().replace('system = "paper-loop.ssd"', f'system = "{SYSTEM.as_posix()}"')
    text = text.replace("stop_time = 10.0", f"stop_time = {stop}")
    text = text.split("[regress]")[0] + f"[regress]\nsteps = [2e-3, 1e-3]\nhorizon = {min(stop, 0.004)}\n"
    path = folder / f"s{stop}.toml"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("contract")
    short = _scenario(tmp, 0.01)
    sweep = tmp / "sweep.toml"
    sweep.write_text(
        f'base = "{short.name}"\nmode = "grid"\nmetrics = ["rms_acceleration"]\n\n'
        '[[axis]]\nname = "mass"\nparameter = "plant.m_s0"\nvalues = [500.0, 600.0]\n'
    )
    done = tmp / "done"  # a finished run folder, copied wherever a test wants one
    assert main(["run", str(short), "--out", str(done), "--quiet"]) == 0
    live = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(3600)"])  # owns "live" locks
    yield {"short": short, "sweep": sweep, "done": done, "bad": tmp / "missing.toml", "live": live.pid}
    live.kill()
    live.wait()


# ---- command lines ------------------------------------------------------------------------------------------
FOLDER_STATES = ("absent", "empty", "done", "foreign", "file", "locked-live", "locked-dead")
ARGS = {
    "run": {"--quiet": [None]},
    "reference": {"--rtol": ["1e-6", "0", "-1", "nan", "x"], "--method": ["DOP853", "RK45", "Euler"]},
    "regress": {
        "--steps": ["2e-3,1e-3", "1e-3", "a,b", "-1e-3,1e-3", "3e-3,1e-3", "inf,1e-3"],
        "--horizon": ["0.004", "-1", "0", "inf", "0.0035"],
        "--threshold": ["plant.z_s=1", "z_s=1", "plant.z_s=x"],
        "--quiet": [None],
    },
    "compare": {
        "--variants": ["passive", "passive,h_infinity", "", "proposed,proposed"],
        "--readme": ["{tmp}/missing.md"],
        "--no-reference": [None],
        "--quiet": [None],
    },
    "sweep": {"--workers": ["0", "-3", "x"], "--scheduler": ["nonsense", "http://x:1", "tcp://h:99999999"]},
    "export-ssp": {},
    "check": {},
}


@st.composite
def command_lines(draw):
    command = draw(st.sampled_from(sorted(ARGS)))
    target = draw(
        st.sampled_from(["short", "short", "sweep", "bad"] if command != "sweep" else ["sweep", "bad"])
    )
    options = {}
    for name, values in ARGS[command].items():
        if draw(st.booleans()):
            options[name] = draw(st.sampled_from(values))
    if command == "sweep" and "--workers" not in options and "--scheduler" not in options:
        options["--workers"] = "0"  # a valid sweep would start a Dask cluster: that is for the signal tests
    state = draw(st.sampled_from(FOLDER_STATES))
    overwrite = command not in ("export-ssp", "check") and draw(st.booleans())
    return command, target, options, state, overwrite


def _prepare(folder: Path, state: str, files) -> None:
    if state == "empty":
        folder.mkdir()
    elif state == "done":
        shutil.copytree(files["done"], folder)
    elif state == "foreign":
        folder.mkdir()
        (folder / "notes.txt").write_text("mine")
    elif state == "file":
        folder.write_text("a file")
    elif state.startswith("locked"):
        shutil.copytree(files["done"], folder)
        pid = files["live"] if state == "locked-live" else 2**22 + 12345  # beyond pid_max: no such process
        (folder / LOCK).write_text(f"{pid}\n")


def _snapshot(folder: Path) -> dict:
    if folder.is_file():
        return {"": folder.read_bytes()}
    if not folder.is_dir():
        return {}
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@settings(max_examples=200, suppress_health_check=list(HealthCheck), deadline=None)
@given(case=command_lines())
def test_every_command_line_keeps_the_exit_code_and_folder_contract(files, tmp_path_factory, case):
    command, target, options, state, overwrite = case
    tmp = tmp_path_factory.mktemp("case")
    out = tmp / ("paper.ssp" if command == "export-ssp" else "out")
    _prepare(out, state, files)
    before = _snapshot(out)
    argv = [command, str(files[target])]
    if command != "check":
        argv += ["--out", str(out)]
    for name, value in options.items():
        argv += [name] if value is None else [name, value.format(tmp=tmp)]
    if overwrite:
        argv.append("--overwrite")
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse: an unknown option or a value of the wrong type
            code = exc.code
    text = err.getvalue()
    assert code in (0, 1, 2), (argv, code, text)
    assert "Traceback" not in text, (argv, text)
    if code == 2:
        assert "error" in text, (argv, text)
    owned = state in ("absent", "empty") or (overwrite and state in ("done", "locked-dead"))
    if command in ("run", "reference", "regress", "compare") and not owned:
        assert code == 2 and _snapshot(out) == before, (argv, state, text)  # never touched
    if state == "foreign" or state == "locked-live":
        assert _snapshot(out) == before, (argv, state)
    if out.is_dir() and command != "sweep":
        # a lock is left only where the command never touched the folder (the lock was there before)
        assert not (out / LOCK).exists() or _snapshot(out) == before, (argv, state)
        if (out / "metadata.json").exists():
            run = json.loads((out / "metadata.json").read_text())["run"]
            assert run["status"] in ("complete", "failed", "interrupted"), (argv, run)
            assert run["complete"] == (run["status"] == "complete")


# ---- signals at random moments of real work --------------------------------------------------------------
def _signal_cases():
    rng = random.Random(2026)
    commands = {
        "run": lambda f: ["run", str(f["run"]), "--quiet"],
        "reference": lambda f: ["reference", str(f["reference"])],
        "regress": lambda f: [
            "regress",
            str(f["regress"]),
            "--steps",
            "2e-3,1e-3",
            "--horizon",
            "0.5",
            "--quiet",
        ],
        "compare": lambda f: ["compare", str(f["run"]), "--variants", "passive,backstepping", "--quiet"],
        "sweep": lambda f: ["sweep", str(f["sweep"]), "--workers", "1", "--quiet"],
    }
    return [
        (name, argv, SIGNALS[k % 3], rng.uniform(0.2, 1.5))
        for name, argv in commands.items()
        for k in range(20)
    ]


def _interrupt(tmp: Path, argv: list[str], signum: int, after: float):
    tmpdir = tmp / "tmp"
    tmpdir.mkdir(parents=True)
    out = tmp / "out"
    env = {**os.environ, "TMPDIR": str(tmpdir)}
    proc = subprocess.Popen(
        [sys.executable, "-m", "pneucosim.orchestrator.cli", *argv, "--out", str(out)],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp,
    )
    time.sleep(after)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=300)
    return proc.returncode, err, out, tmpdir


def test_signals_at_random_moments_end_every_command_complete_or_marked(tmp_path):
    """20 signals per command that runs simulations (SIGINT, SIGTERM, SIGHUP in turn), two processes at a
    time: exit 0 or 128 + n, the folder complete or marked interrupted, no lock, no extraction folder left."""
    f = {
        "run": _scenario(tmp_path, 2.0),
        "reference": _scenario(tmp_path, 1.0),
        "regress": _scenario(tmp_path, 0.5),
    }
    f["sweep"] = tmp_path / "sweep.toml"
    f["sweep"].write_text(
        f'base = "{f["regress"].name}"\nmode = "grid"\nmetrics = ["rms_acceleration"]\n\n'
        '[[axis]]\nname = "mass"\nparameter = "plant.m_s0"\nvalues = [500.0, 550.0, 600.0]\n'
    )
    cases = _signal_cases()
    with concurrent.futures.ThreadPoolExecutor(max_workers=2) as pool:
        futures = {
            pool.submit(_interrupt, tmp_path / f"{name}-{i}", argv(f), signum, after): (name, signum, after)
            for i, (name, argv, signum, after) in enumerate(cases)
        }
        for fut in concurrent.futures.as_completed(futures):
            name, signum, after = futures[fut]
            code, err, out, tmpdir = fut.result()
            where = f"{name}, {signal.Signals(signum).name} after {after:.2f} s: exit {code}\n{err[-2000:]}"
            assert "Traceback" not in err, where
            if code == -signum:  # before pneucosim's handlers existed (interpreter start-up): nothing written
                assert not out.exists(), where
                continue
            assert code in (0, 128 + signum), where
            assert not (out / LOCK).exists(), where
            assert not [p for p in tmpdir.iterdir() if p.name.startswith("pneucosim-fmu-")], where
            if name == "sweep":
                for line in (
                    (out / "cases.jsonl").read_text().splitlines() if (out / "cases.jsonl").exists() else []
                ):
                    json.loads(line)
                continue
            if out.exists():
                run = json.loads((out / "metadata.json").read_text())["run"]
                assert run["status"] in ("complete", "interrupted"), where
                assert (run["status"] == "complete") == run["complete"], where
                if code == 0:
                    assert run["complete"], where
