"""The contract of an output folder (``orchestrator/engine/runfolder.py``): one run owns it, every end of a run —
success, failure, SIGINT, SIGTERM, SIGHUP, ``kill -9`` — leaves it complete or marked, nothing of another run
is in it, and no FMU extraction folder is left in the temp dir. Sweeps resume only their own current cases."""

from __future__ import annotations

import json
import os
import random
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pneucosim.orchestrator.cli import main

from tests.engine.test_reliability import _scenario, fault_fmus  # noqa: F401  (the fixture)

pytestmark = pytest.mark.integration
ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "scenarios" / "paper-sine.toml"


def _short(tmp_path, stop=0.05) -> Path:
    text = PAPER.read_text().replace(
        'system = "paper-loop.ssd"', f'system = "{ROOT / "scenarios" / "paper-loop.ssd"}"'
    )
    text = re.sub(r"^step = .*$", "step = 1e-3", text, flags=re.M)  # a row per step (paper-sine: 0.125 ms)
    path = tmp_path / "short.toml"
    path.write_text(text.replace("stop_time = 10.0", f"stop_time = {stop}"))
    return path


def _meta(folder: Path) -> dict:
    return json.loads((folder / "metadata.json").read_text())["run"]


def _rows_are_whole(csv: Path) -> int:
    lines = csv.read_text().split("\n")
    assert lines[-1] == "", "the file ends in the middle of a row"
    width = lines[0].count(",")
    assert lines[0].startswith('"time"') and all(line.count(",") == width for line in lines[1:-1])
    return len(lines) - 2


def test_an_output_folder_must_be_new_or_empty_unless_overwritten(tmp_path, capsys):
    sc = _short(tmp_path)
    out = tmp_path / "run"
    assert main(["run", str(sc), "--out", str(out), "--quiet"]) == 0
    assert _meta(out)["status"] == "complete" and _meta(out)["complete"] is True
    assert not (out / ".pneucosim.lock").exists()
    assert main(["run", str(sc), "--out", str(out), "--quiet"]) == 2
    assert "is not empty" in capsys.readouterr().err
    (out / "stale.txt").write_text("from an earlier run")
    assert main(["run", str(sc), "--out", str(out), "--quiet", "--overwrite"]) == 0
    assert not (out / "stale.txt").exists() and _meta(out)["complete"]
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "thesis.tex").write_text("do not delete")
    for command in (
        ["run", str(sc), "--quiet"],
        ["reference", str(sc)],
        ["regress", str(sc), "--steps", "2e-3,1e-3", "--quiet"],
    ):
        assert main([*command, "--out", str(foreign), "--overwrite"]) == 2
        assert "was not written by pneucosim" in capsys.readouterr().err
    assert (foreign / "thesis.tex").read_text() == "do not delete"


@pytest.mark.parametrize(
    "argv",
    [
        ["run", "{sc}", "--out", "{file}"],
        ["run", "{sc}", "--out", "{file}/sub"],
        ["reference", "{sc}", "--out", "{file}"],
        ["reference", "{sc}", "--rtol", "0"],
        ["reference", "{sc}", "--rtol", "nan"],
        ["reference", "{sc}", "--baseline", "{file}"],
        ["regress", "{sc}", "--out", "{file}"],
        ["regress", "{sc}", "--horizon", "-1"],
        ["regress", "{sc}", "--steps", "1e-3"],
        ["compare", "{sc}", "--out", "{file}"],
        ["compare", "{sc}", "--readme", "{tmp}/missing.md"],
        ["compare", "{sc}", "--variants", "proposed,h_infinity"],
        ["export-ssp", "{sc}", "--out", "{tmp}"],
        ["export-ssp", "{sc}", "--out", "{tmp}/paper.zip"],
        ["export-ssp", "{sc}", "--out", "{file}/paper.ssp"],
        ["build", "--out", "{file}"],
    ],
    ids=lambda a: " ".join(a[:1] + a[2:]),
)
def test_bad_arguments_are_refused_before_any_work(tmp_path, capsys, argv):
    sc = _short(tmp_path)
    file = tmp_path / "a-file"
    file.write_text("x")
    argv = [a.format(sc=sc, file=file, tmp=tmp_path) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "error" in err
    flag = next((a for a in argv if a.startswith("--")), None)
    assert flag in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a-file", "short.toml"]


def test_a_folder_in_use_is_refused_and_a_dead_owner_s_lock_taken_over(tmp_path, capsys):
    sc = _short(tmp_path)
    out = tmp_path / "run"
    out.mkdir()
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        (out / ".pneucosim.lock").write_text(f"{sleeper.pid}\n")
        assert main(["run", str(sc), "--out", str(out), "--quiet", "--overwrite"]) == 2
        assert f"in use by another pneucosim run (pid {sleeper.pid})" in capsys.readouterr().err
    finally:
        sleeper.kill()
        sleeper.wait()
    assert main(["run", str(sc), "--out", str(out), "--quiet", "--overwrite"]) == 0
    assert _meta(out)["complete"] and not (out / ".pneucosim.lock").exists()


def _start(args, tmp_path, tmpdir):
    env = {**os.environ, "TMPDIR": str(tmpdir)}
    return subprocess.Popen(
        [sys.executable, "-m", "pneucosim.orchestrator.cli", *args],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
    )


def _wait_for_rows(csv: Path, proc, timeout=60.0):
    """Until the recorder has flushed some rows (the loop is running), or the process ended."""
    end = time.monotonic() + timeout
    while time.monotonic() < end and proc.poll() is None:
        if csv.exists() and csv.stat().st_size > 2000:
            return
        time.sleep(0.02)


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP], ids=lambda s: s.name)
def test_a_signal_stops_a_run_at_a_communication_point(tmp_path, signum):
    """Sent at seeded random moments of a real run: exit 128 + n, whole rows, marked interrupted, FMUs freed."""
    rng = random.Random(signum)
    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()
    long = _short(tmp_path, stop=60.0)  # several seconds of stepping: the signal lands inside the loop
    for k in range(2):
        out = tmp_path / f"run{k}"
        proc = _start(["run", str(long), "--out", str(out), "--quiet"], tmp_path, tmpdir)
        _wait_for_rows(out / "results.csv", proc)
        time.sleep(rng.uniform(0.0, 1.5))
        proc.send_signal(signum)
        _, err = proc.communicate(timeout=120)
        run = _meta(out)
        assert proc.returncode == 128 + signum, err
        if run["complete"]:  # the loop had finished: the results stand, the exit status says "signalled"
            continue
        assert run["status"] == "interrupted" and not run["complete"], run
        assert run["steps_done"] == _rows_are_whole(out / "results.csv") - 1
        assert not (out / ".pneucosim.lock").exists()
        assert list(tmpdir.iterdir()) == [], "FMU extraction folders left behind"


def test_after_kill_9_the_rows_are_whole_the_folder_says_running_and_the_next_run_cleans_up(tmp_path):
    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()
    out = tmp_path / "run"
    proc = _start(["run", str(PAPER), "--out", str(out), "--quiet"], tmp_path, tmpdir)
    _wait_for_rows(out / "results.csv", proc)
    proc.kill()
    proc.communicate()
    assert _rows_are_whole(out / "results.csv") >= 1
    run = _meta(out)
    assert run["status"] == "running" and not run["complete"] and run["pid"] == proc.pid
    assert not (out / "metrics.json").exists() and not (out / "report.md").exists()
    leaked = [p.name for p in tmpdir.iterdir()]
    assert leaked and all(n.startswith(f"pneucosim-fmu-{proc.pid}-") for n in leaked)
    # the next run (into another folder, or this one with --overwrite: its lock's owner is dead) cleans up
    again = _start(
        ["run", str(_short(tmp_path)), "--out", str(out), "--quiet", "--overwrite"], tmp_path, tmpdir
    )
    _, err = again.communicate(timeout=120)
    assert again.returncode == 0, err
    assert _meta(out)["complete"] and list(tmpdir.iterdir()) == []


SWEEP = """base = "short.toml"
mode = "grid"
metrics = ["rms_acceleration"]

[[axis]]
name = "mass"
parameter = "plant.m_s0"
values = [500.0, 600.0]
"""


def _cases(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "cases.jsonl").read_text().splitlines()]


def test_a_sweep_resumes_only_its_current_cases(tmp_path):
    _short(tmp_path)
    path = tmp_path / "sweep.toml"
    path.write_text(SWEEP)
    out = tmp_path / "out"
    argv = ["sweep", str(path), "--out", str(out), "--workers", "1", "--quiet"]
    assert main(argv) == 0
    first = _cases(out)
    assert len(first) == 2 and all(r["status"] == "ok" for r in first)
    # a torn last line (a kill while writing) is dropped and that case runs again
    text = (out / "cases.jsonl").read_text()
    (out / "cases.jsonl").write_text(text[: len(text) - 40])
    assert main(argv) == 0
    assert [r["case"] for r in _cases(out)] == [r["case"] for r in first]
    assert [r["rms_acceleration"] for r in _cases(out)] == [r["rms_acceleration"] for r in first]
    # a changed base scenario makes every old result stale; a new axis value runs only itself
    (tmp_path / "short.toml").write_text((tmp_path / "short.toml").read_text().replace("0.05", "0.04"))
    path.write_text(SWEEP.replace("[500.0, 600.0]", "[500.0, 600.0, 700.0]"))
    assert main(argv) == 0
    now = _cases(out)
    assert len(now) == 3 and not {r["identity"] for r in now} & {r["identity"] for r in first}
    assert all(r["rms_acceleration"] != f["rms_acceleration"] for r, f in zip(now, first))
    lines = (out / "sweep.csv").read_text().splitlines()
    assert len(lines) == 4


def test_a_case_that_kills_its_worker_is_recorded_and_the_sweep_goes_on(tmp_path, fault_fmus):  # noqa: F811
    base = _scenario(tmp_path, fault_fmus["FaultInjector"], "none", stop=0.1)
    path = tmp_path / "sweep.toml"
    path.write_text(
        f'base = "{base.name}"\nmode = "grid"\nmetrics = ["rms_acceleration"]\n\n'
        '[[axis]]\nname = "mode"\nparameter = "fault.mode"\nvalues = ["none", "exit"]\n'
        '[[axis]]\nname = "at"\nparameter = "fault.at"\nvalues = [0.02, 0.05]\n'
    )
    out = tmp_path / "out"
    argv = ["sweep", str(path), "--out", str(out), "--workers", "1", "--quiet"]
    assert main(argv) == 0
    # the cases that finished on a worker another case then killed (their results, the scattered inputs
    # lost with it) ran again: only the cases that kill their worker are failures
    status = sorted((r["mode"], r["at"], r["status"]) for r in _cases(out))
    assert status == [
        ("exit", 0.02, "failed"),
        ("exit", 0.05, "failed"),
        ("none", 0.02, "ok"),
        ("none", 0.05, "ok"),
    ]
    assert all("worker process died: KilledWorker" in r["error"] for r in _cases(out) if r["mode"] == "exit")
    assert (out / "sweep.csv").read_text().count("\n") == 5
    before = _cases(out)
    assert main(argv) == 0
    assert _cases(out) == before  # a resume does not run it again
    assert main([*argv, "--retry-failed"]) == 0
    again = _cases(out)
    assert [r["status"] for r in again if r["mode"] == "exit"] == ["failed"] * 2 and len(again) == 4


def test_a_sweep_axis_that_names_nothing_is_refused_before_any_case(tmp_path, capsys):
    _short(tmp_path)
    path = tmp_path / "sweep.toml"
    out = tmp_path / "out"
    for wrong, said in (
        ("tyre.m_s0", "no component 'tyre'"),
        ("plant.m_s9", "plant.m_s9 is not a parameter"),
    ):
        path.write_text(SWEEP.replace("plant.m_s0", wrong))
        assert main(["check", str(path)]) == 2
        assert said in capsys.readouterr().err
        assert main(["sweep", str(path), "--out", str(out), "--workers", "1", "--quiet"]) == 2
        assert said in capsys.readouterr().err and not out.exists()


def test_an_fmu_with_a_damaged_entry_is_refused_by_check_and_run(tmp_path, capsys):
    import shutil
    import zipfile

    from pneucosim.fmus.wrappers import builder

    fmus, _ = builder.ensure_built()
    build = tmp_path / "build"
    shutil.copytree(fmus["RoadProfile"].parent, build, ignore=shutil.ignore_patterns("*.json"))
    fmu = build / "RoadProfile.fmu"
    data = bytearray(fmu.read_bytes())
    with zipfile.ZipFile(fmu) as zf:
        info = zf.getinfo("modelDescription.xml")
    start = info.header_offset + 30 + len(info.filename.encode()) + len(info.extra)
    data[start + info.compress_size // 2] ^= 0xFF  # one flipped byte inside the compressed data
    fmu.write_bytes(bytes(data))
    ssd = (ROOT / "scenarios" / "paper-loop.ssd").read_text().replace("../fmus/build", build.as_posix())
    (tmp_path / "loop.ssd").write_text(ssd)
    sc = tmp_path / "s.toml"
    sc.write_text(
        _short(tmp_path).read_text().replace(str(ROOT / "scenarios" / "paper-loop.ssd"), "loop.ssd")
    )
    for argv in (["check", str(sc)], ["run", str(sc), "--out", str(tmp_path / "out"), "--quiet"]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert "RoadProfile.fmu" in err and "CRC" in err, err
    assert not (tmp_path / "out").exists()


def test_a_sweep_interrupted_three_times_ends_equal_to_an_uninterrupted_one(tmp_path):
    """SIGTERM at seeded random moments of three sweep runs into one folder, then a last run to the end:
    every case exactly once, and sweep.csv equal to that of a sweep never interrupted (wall times aside)."""
    _short(tmp_path, stop=0.3)
    path = tmp_path / "sweep.toml"
    path.write_text(SWEEP.replace("[500.0, 600.0]", "[450.0, 500.0, 550.0, 600.0, 650.0, 700.0]"))
    rng = random.Random(15)
    out = tmp_path / "interrupted"
    argv = ["sweep", str(path), "--out", str(out), "--workers", "1", "--quiet"]
    log = out / "cases.jsonl"
    for _ in range(3):
        size = log.stat().st_size if log.exists() else 0
        proc = _start(argv, tmp_path, tmp_path)
        end = time.monotonic() + 60
        while (
            time.monotonic() < end
            and proc.poll() is None
            and not (log.exists() and log.stat().st_size > size)
        ):
            time.sleep(0.05)  # until the cluster is up and one more case is in
        time.sleep(rng.uniform(0.0, 1.0))
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=120)
        assert proc.returncode in (0, 128 + signal.SIGTERM), err
    assert main(argv) == 0
    assert main(["sweep", str(path), "--out", str(tmp_path / "whole"), "--workers", "1", "--quiet"]) == 0

    def table(folder):
        lines = (folder / "sweep.csv").read_text().splitlines()
        return [line.rsplit(",", 1)[0] for line in lines]  # the last column is the wall time

    assert table(out) == table(tmp_path / "whole")
    cases = [r["case"] for r in _cases(out)]
    assert len(cases) == len(set(cases)) == 6


def test_a_sweep_never_writes_into_a_folder_that_holds_something_else(tmp_path, capsys):
    _short(tmp_path)
    path = tmp_path / "sweep.toml"
    path.write_text(SWEEP)
    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("do not touch")
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1", "--quiet"]) == 2
    assert "holds no sweep to resume" in capsys.readouterr().err
    assert [p.name for p in out.iterdir()] == ["thesis.tex"]


@pytest.mark.parametrize(
    "command",
    [
        ["run", "scenarios/paper-sine.toml"],
        ["reference", "scenarios/paper-sine.toml"],
        ["regress", "scenarios/paper-sine.toml"],
        ["compare", "scenarios/paper-sine.toml"],
        ["tune", "scenarios/paper-sine.toml", "--params", "k1"],
        ["sweep", "scenarios/sweep-mass-road.toml"],
    ],
    ids=lambda c: c[0],
)
def test_a_dangling_symlink_as_out_is_refused_with_a_message(tmp_path, capsys, command):
    """Once a FileExistsError traceback (regress, compare, tune)."""
    from pneucosim.orchestrator.cli import main

    out = tmp_path / "out"
    out.symlink_to(tmp_path / "gone")
    argv = [str(ROOT / a) if a.startswith("scenarios/") else a for a in command]
    assert main([*argv, "--out", str(out)]) == 2
    assert "is a symbolic link to" in capsys.readouterr().err
    assert not (tmp_path / "gone").exists()
