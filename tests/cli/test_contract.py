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
import re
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
ROOT = Path(__file__).resolve().parents[2]
#: a traceback line in a file of pneucosim's own code: never allowed after a signal
OURS = re.compile(r'File "' + re.escape(str(ROOT)) + r"/(api|fmus|controller|orchestrator)/")
PAPER = ROOT / "scenarios" / "paper-sine.toml"
SYSTEM = ROOT / "scenarios" / "paper-loop.ssd"
SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
#: the command as a user types it: the launcher, which holds the signals back while the interpreter starts
PNEUCOSIM = Path(sys.executable).parent / "pneucosim"
#: whether this env can block signals as the launcher asks (GNU coreutils 9.0): then no start-up traceback
BLOCKS = subprocess.run(["env", "--block-signal=INT", "true"], capture_output=True).returncode == 0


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


# ---- tune and sweep command lines: every bad one refused before any folder is touched -------------------
#: value pools per option: the first are valid, the rest not (a drawn line always holds one bad value)
DASK_ARGS = {
    "tune": {
        "--params": (["k1", "k1,omegaG"], ["nosuch", "variant", "", "k1,,k2", "k1,nosuch"]),
        "--budget": (["8", "40"], ["0", "3", "-1", "x", "2000000"]),
        "--seed": (["1", "7"], ["-1", str(2**32), "x"]),
        "--min-adaptation": (["0.05", "0"], ["-1", "nan", "inf", "x"]),
        "--workers": (["1", "2"], ["0", "-2", "x"]),
        "--scheduler": ([], ["nonsense", "tcp://h:99999999", "tcp://:1"]),
    },
    "sweep": {
        "--workers": (["1", "2"], ["0", "-3", "x"]),
        "--scheduler": ([], ["nonsense", "tcp://h:99999999", "tcp://:1"]),
        "--retry-failed": ([None], []),
    },
}
DASK_TARGETS = {
    "tune": ["short", "tuning", "bad-tuning", "sweep", "bad"],
    "sweep": ["sweep", "bad-sweep", "short", "bad"],
}


@pytest.fixture(scope="module")
def dask_files(files, tmp_path_factory):
    """The contract's files and a good and a bad tuning file and a bad sweep file beside them."""
    tmp = files["short"].parent
    (tmp / "tuning.toml").write_text(f'base = "{files["short"].name}"\nbudget = 8\n[[param]]\nname = "k1"\n')
    (tmp / "bad-tuning.toml").write_text(
        f'base = "{files["short"].name}"\nbudget = 0\nfiner = 0\n[[param]]\nname = "k1"\nlow = "abc"\n'
        '[[param]]\nname = "k1"\nlog = "no"\n'
    )
    (tmp / "bad-sweep.toml").write_text(
        f'base = "{files["short"].name}"\nmode = "monte-carlo"\nsamples = 10000000\n[[axis]]\nname = "m"\n'
        'parameter = "plant.nosuch"\nvalues = []\n'
    )
    return {**files, "tuning": tmp / "tuning.toml", "bad-tuning": tmp / "bad-tuning.toml",
            "bad-sweep": tmp / "bad-sweep.toml"}  # fmt: skip


@st.composite
def dask_command_lines(draw):
    command = draw(st.sampled_from(sorted(DASK_ARGS)))
    target = draw(st.sampled_from(DASK_TARGETS[command]))
    options = {}
    for name, (good, _) in DASK_ARGS[command].items():
        if good and draw(st.booleans()):
            options[name] = draw(st.sampled_from(good))
    bad_target = (
        target in ("bad", "bad-tuning", "bad-sweep")
        or (command == "tune" and target == "sweep")
        or (command == "sweep" and target == "short")
    )
    tuning_file = command == "tune" and target in ("tuning", "bad-tuning")
    if tuning_file:  # a tuning file names its parameters itself
        options.pop("--params", None)
    elif command == "tune" and "--params" not in options:
        options["--params"] = draw(st.sampled_from(["k1", "nosuch"]))
    poisoned = [
        n for n, (_, bad) in DASK_ARGS[command].items() if bad and not (tuning_file and n == "--params")
    ]
    if not bad_target or draw(st.booleans()):  # at least one bad value, so that no cluster ever starts
        name = draw(st.sampled_from(poisoned))
        options[name] = draw(st.sampled_from(DASK_ARGS[command][name][1]))
    state = draw(st.sampled_from(FOLDER_STATES))
    overwrite = draw(st.booleans())
    return command, target, options, state, overwrite


@settings(max_examples=200, suppress_health_check=list(HealthCheck), deadline=None)
@given(case=dask_command_lines())
def test_every_bad_tune_or_sweep_command_line_is_refused_before_any_folder_is_touched(
    dask_files, tmp_path_factory, case
):
    """200 tune and sweep command lines, each with at least one bad file, option or value: exit 2 with a
    message, no traceback, and the output folder as it was (an absent one not made), whatever its state."""
    command, target, options, state, overwrite = case
    tmp = tmp_path_factory.mktemp("dask")
    out = tmp / "out"
    _prepare(out, state, dask_files)
    before = _snapshot(out)
    argv = [command, str(dask_files[target]), "--out", str(out), "--quiet"]
    for name, value in options.items():
        argv += [name] if value is None else [name, value]
    if overwrite:
        argv.append("--overwrite")
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse: a value of the wrong type
            code = exc.code
    text = err.getvalue()
    assert code == 2, (argv, code, text)
    assert "Traceback" not in text and "error" in text, (argv, text)
    assert _snapshot(out) == before and out.exists() == (state != "absent"), (argv, state)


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
        [str(PNEUCOSIM), *argv, "--out", str(out)],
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
            if (
                "Traceback" in err
            ):  # only the interpreter's own start-up (tests/cli/test_signals_at_start.py),
                assert not BLOCKS, where  # and only where the launcher cannot hold the signals back
                assert not OURS.search(err) and "<frozen site>" in err, where
                assert not out.exists(), where
                continue
            if code == -signum:  # before the launcher handed over: nothing written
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


# ---- sweeps and tunings: Ctrl-C to the process group, folders of others, the scheduler ----------------------
def _own_session(argv: list[str], out: Path, tmpdir: Path, cwd: Path) -> subprocess.Popen:
    """The command as a terminal runs it: the leader of its own process group, so that ``os.killpg`` sends a
    signal to it and every process it started (its local Dask workers among them), as Ctrl-C does."""
    tmpdir.mkdir(parents=True, exist_ok=True)
    return subprocess.Popen(
        [str(PNEUCOSIM), *argv, "--out", str(out)],
        env={**os.environ, "TMPDIR": str(tmpdir)},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        cwd=cwd,
        start_new_session=True,
    )


def _rows(log: Path) -> list[dict]:
    """The log's rows; a last line that SIGKILL cut short is no row (the next resume mends it)."""
    lines = log.read_text().splitlines() if log.exists() else []
    rows = []
    for i, line in enumerate(lines):
        try:
            rows.append(json.loads(line))
        except ValueError:
            assert i == len(lines) - 1, f"{log}: line {i + 1} of {len(lines)} is not whole"
    return rows


def _wait_for_a_new_row(proc: subprocess.Popen, log: Path, before: int, timeout: float = 180.0) -> None:
    """Until ``log`` holds more than ``before`` rows (the cluster is up and a case ran) or the command ended."""
    end = time.monotonic() + timeout
    while proc.poll() is None and len(_rows(log)) <= before:
        assert time.monotonic() < end, f"no new row in {log} after {timeout} s"
        time.sleep(0.05)


@pytest.fixture(scope="module")
def own_fmus(fmu_dir, tmp_path_factory) -> Path:
    """The paper's loop on FMUs of this test session (``fmus/build`` may be rebuilt meanwhile by others)."""
    ssd = tmp_path_factory.mktemp("own_fmus") / "loop.ssd"
    ssd.write_text(SYSTEM.read_text().replace("../fmus/build", fmu_dir.as_posix()))
    return ssd


def _own_scenario(folder: Path, stop: float, ssd: Path) -> Path:
    path = _scenario(folder, stop)
    path.write_text(path.read_text().replace(SYSTEM.as_posix(), ssd.as_posix()))
    return path


def _dask_commands(tmp: Path, stop: float, ssd: Path) -> dict:
    """A tiny sweep and a tiny tuning of one short scenario, as command lines without ``--out``."""
    base = _own_scenario(tmp, stop, ssd)
    sweep = tmp / "sweep.toml"
    sweep.write_text(
        f'base = "{base.name}"\nmode = "grid"\nmetrics = ["rms_acceleration"]\n\n'
        '[[axis]]\nname = "mass"\nparameter = "plant.m_s0"\n'
        f"values = [{', '.join(f'{450.0 + 10 * i}' for i in range(SIGNALS_PER_COMMAND + 4))}]\n"
    )
    budget = str(SIGNALS_PER_COMMAND + 4)
    return {
        "sweep": (["sweep", str(sweep)], "cases.jsonl"),
        "tune": (["tune", str(base), "--params", "k1,omegaG", "--budget", budget], "evaluations.jsonl"),
    }


#: signals sent to one sweep and to one tuning, each followed by a resume (#24: at least 20)
SIGNALS_PER_COMMAND = 20
#: what a terminal, a service manager or an out-of-memory killer sends: the first three stop at a safe point,
#: SIGKILL at once (a resume takes the dead command's folder over)
KILLS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGINT, signal.SIGKILL)


@pytest.mark.slow
@pytest.mark.parametrize("command", ["sweep", "tune"])
def test_signals_to_a_sweep_or_tuning_lose_double_and_fail_nothing(tmp_path, own_fmus, command):
    """20 signals to the whole process group, workers included (SIGINT, SIGTERM, SIGHUP and SIGKILL in
    turn), each at a seeded random moment after the command made progress and each followed by a resume
    into the same folder, then a last resume to the end: exit 128 + n (or 0 if the work was done first; -9
    for SIGKILL), the folder marked (a killed one says running and is taken over), no row of a case it
    interrupted, and in the end every evaluation of an uninterrupted run exactly once, with the same result.
    Once, the workers died of the terminal's SIGINT and their cases were recorded as failed (a tuning read
    them back as score 1000)."""
    base_argv, log_name = _dask_commands(tmp_path, 0.5 if command == "sweep" else 0.2, own_fmus)[command]
    argv = [*base_argv, "--workers", "2", "--quiet"]
    whole = tmp_path / "whole"
    assert main([*argv, "--out", str(whole)]) == 0
    out = tmp_path / "stopped"
    log = out / log_name
    rng = random.Random(f"ctrl-c {command}")
    for k in range(SIGNALS_PER_COMMAND):
        signum = KILLS[k % len(KILLS)]
        proc = _own_session(argv, out, tmp_path / f"tmp{k}", tmp_path)
        _wait_for_a_new_row(proc, log, len(_rows(log)))
        time.sleep(rng.uniform(0.0, 1.0))
        with contextlib.suppress(ProcessLookupError):  # it may have ended first
            os.killpg(proc.pid, signum)
        _, err = proc.communicate(timeout=300)
        where = f"{command}, {signal.Signals(signum).name} {k}: exit {proc.returncode}\n{err[-3000:]}"
        run = json.loads((out / "metadata.json").read_text())["run"]
        if signum == signal.SIGKILL:
            assert proc.returncode in (0, -signal.SIGKILL), where
            assert run["command"] == command, where
        else:
            assert proc.returncode in (0, 128 + signum), where
            assert "Traceback" not in err, where
            assert not (out / LOCK).exists(), where
            assert run["command"] == command and run["status"] in ("interrupted", "complete"), where
        if proc.returncode == 0:
            assert run["status"] == "complete", where
        rows = _rows(log)
        assert all(r["status"] == "ok" for r in rows), where  # none falsely failed
        assert len({r["case"] for r in rows}) == len(rows), where  # none doubled
    assert main([*argv, "--out", str(out)]) == 0
    got, want = ({r["case"]: r for r in _rows(folder / log_name)} for folder in (out, whole))
    assert len(got) == len(_rows(log)) and sorted(got) == sorted(want)  # none lost, none doubled
    key = "rms_acceleration" if command == "sweep" else "score"
    assert all(got[c]["status"] == "ok" and got[c][key] == want[c][key] for c in want)
    assert json.loads((out / "metadata.json").read_text())["run"]["status"] == "complete"
    if command == "tune":
        a, b = (json.loads((f / "tuning.json").read_text()) for f in (whole, out))
        assert a["best"] == b["best"] and a["score"] == b["score"]


def test_sweep_and_tune_refuse_the_folder_of_a_killed_run(tmp_path, own_fmus, capsys):
    """A ``run`` killed with -9 leaves ``metadata.json`` saying running and its lock: that folder is the
    run's, and a sweep or a tuning once took it as its own and wrote beside its results."""
    commands = _dask_commands(tmp_path, 0.01, own_fmus)
    out = tmp_path / "killed"
    assert main(["run", commands["tune"][0][1], "--out", str(out), "--quiet"]) == 0
    meta = json.loads((out / "metadata.json").read_text())
    meta["run"].update(status="running", complete=False, pid=2**22 + 12345)  # beyond pid_max: dead
    (out / "metadata.json").write_text(json.dumps(meta))
    (out / LOCK).write_text(f"{2**22 + 12345}\n")
    before = _snapshot(out)
    for argv, _ in commands.values():
        assert main([*argv, "--workers", "1", "--out", str(out), "--quiet"]) == 2
        err = capsys.readouterr().err
        assert "holds the output of `pneucosim run`, not a" in err and "--overwrite" in err, err
        assert _snapshot(out) == before


def test_a_tuning_folder_resumes_only_its_own_tuning_and_mends_a_torn_line(tmp_path, own_fmus, capsys):
    """A different tuning into a tuning's folder is refused (once both tunings' rows were mixed), its
    ``--overwrite`` replaces it (once refused, as not pneucosim's), and a torn last line of the log is
    dropped and its evaluation run again, not joined to the next row and lost for good."""
    out = tmp_path / "tuning"
    base = _dask_commands(tmp_path, 0.01, own_fmus)["tune"][0][1]
    argv = ["tune", base, "--params", "k1", "--budget", "4", "--workers", "1", "--quiet"]
    assert main([*argv, "--out", str(out)]) == 0
    log = out / "evaluations.jsonl"
    whole = _rows(log)
    assert len(whole) >= 4 and json.loads((out / "metadata.json").read_text())["run"]["status"] == "complete"
    text = log.read_text()
    log.write_text(text[: len(text) - 25])  # killed while writing its last row
    assert main([*argv, "--out", str(out)]) == 0
    assert _rows(log) == whole[:-1] + [{**whole[-1], "wall_time": _rows(log)[-1]["wall_time"]}]
    capsys.readouterr()
    before = _snapshot(out)
    for other in (["--seed", "2"], ["--budget", "5"]):
        assert main([*argv, *other, "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert "holds another tune: its specification" in err and "--overwrite" in err, err
        assert _snapshot(out) == before
    assert main([*argv, "--seed", "2", "--out", str(out), "--overwrite"]) == 0
    new = _rows(log)
    assert new and {r["context"] for r in new}.isdisjoint({r["context"] for r in whole})
    assert json.loads((out / "metadata.json").read_text())["run"]["status"] == "complete"


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("command", ["sweep", "tune"])
def test_a_scheduler_address_where_nothing_answers_is_refused_at_once(tmp_path, own_fmus, capsys, command):
    """``tune`` once waited 22 s and failed with scipy's "The map-like callable must be of the form ..."."""
    address = f"tcp://127.0.0.1:{_free_port()}"
    argv = _dask_commands(tmp_path, 0.01, own_fmus)[command][0]
    out = tmp_path / "out"
    t0 = time.monotonic()
    assert main([*argv, "--scheduler", address, "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"--scheduler: 1 problem(s):\n  - {address!r}: no Dask scheduler answers there" in err, err
    assert not out.exists() and time.monotonic() - t0 < 15


@pytest.mark.slow
@pytest.mark.parametrize("command", ["sweep", "tune"])
def test_a_scheduler_lost_mid_way_ends_with_a_message_and_the_work_resumes(tmp_path, own_fmus, command):
    """The scheduler killed after the first row: exit 1 with a message that says what happened and how to
    resume (once 3-4 tracebacks), the folder marked failed, no row failed for it; the resume completes."""
    base_argv, log_name = _dask_commands(tmp_path, 1.0 if command == "sweep" else 0.2, own_fmus)[command]
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "TMPDIR": str(tmp_path)}
    dask = [sys.executable, "-m"]
    started = [
        subprocess.Popen(
            [
                *dask,
                "distributed.cli.dask_scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                str(port),
                "--dashboard-address",
                "127.0.0.1:0",
            ],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        ),  # fmt: skip
    ]
    try:
        import socket

        end = time.monotonic() + 120
        while True:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                assert time.monotonic() < end, "the scheduler did not start"
                time.sleep(0.1)
        started.append(
            subprocess.Popen(
                [
                    *dask,
                    "distributed.cli.dask_worker",
                    address,
                    "--nthreads",
                    "1",
                    "--nworkers",
                    "1",
                    "--no-dashboard",
                ],
                env=env,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
                start_new_session=True,
            )  # fmt: skip
        )
        out = tmp_path / "out"
        log = out / log_name
        proc = _own_session([*base_argv, "--scheduler", address, "--quiet"], out, tmp_path / "tmp", tmp_path)
        _wait_for_a_new_row(proc, log, 0)
        os.killpg(started[0].pid, signal.SIGKILL)
        _, err = proc.communicate(timeout=300)
    finally:
        for p in started:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    where = f"exit {proc.returncode}\n{err[-3000:]}"
    assert proc.returncode == 1, where
    assert "Traceback" not in err, where
    assert f"lost the connection to the Dask scheduler at {address}" in err and "To resume" in err, where
    run = json.loads((out / "metadata.json").read_text())["run"]
    assert run["status"] == "failed" and not (out / LOCK).exists(), where
    rows = _rows(log)
    assert rows and all(r["status"] == "ok" for r in rows), where
    assert main([*base_argv, "--workers", "1", "--quiet", "--out", str(out)]) == 0
    again = _rows(log)
    assert again[: len(rows)] == rows and len({r["case"] for r in again}) == len(again)
    assert all(r["status"] == "ok" for r in again)
