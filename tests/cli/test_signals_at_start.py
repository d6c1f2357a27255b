"""A Ctrl-C at any moment from the process's start, imports included, ends ``pneucosim`` with 130 and one
line, never a traceback (#26).

``pneucosim`` is a sh launcher (orchestrator/bin/pneucosim) that execs the console script ``pneucosim-cli``
with SIGHUP, SIGINT and SIGTERM blocked; the package's first line (``api/__init__.py``) installs its handler and
unblocks them, and the command holds them from ``orchestrator/cli/main.py`` on. A signal of the interpreter's own
start-up (``site`` and the script's first import statement) therefore waits for pneucosim's handler. Before
the launcher execs, the shell dies of the signal (the shell's 130, ``-2`` here), printing nothing. The test
draws its moments over the whole command, start-up included. Where ``env`` cannot block signals (coreutils
before 9.0, BSD), the interpreter's start-up is Python's: a traceback from it alone is then counted and shown.
"""

from __future__ import annotations

import concurrent.futures
import os
import random
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PNEUCOSIM = Path(sys.executable).parent / "pneucosim"
#: a line of a traceback in a file of this checkout (api/, fmus/, controller/, orchestrator/)
OURS = re.compile(r'File "' + re.escape(str(ROOT)) + r"/(api|fmus|controller|orchestrator)/")
TRIES = 50


def _scenario(tmp: Path) -> Path:
    text = (ROOT / "scenarios" / "paper-sine.toml").read_text()
    path = tmp / "short.toml"
    path.write_text(text.replace('system = "paper-loop.ssd"', f'system = "{ROOT}/scenarios/paper-loop.ssd"')
                    .replace("stop_time = 10.0", "stop_time = 0.5"))  # fmt: skip
    return path


def _once(argv: list[str], after: float) -> tuple[int, str, float]:
    t0 = time.perf_counter()
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)  # fmt: skip
    time.sleep(max(0.0, after - (time.perf_counter() - t0)))
    try:
        os.killpg(proc.pid, signal.SIGINT)  # as a terminal sends it: to the whole process group
    except ProcessLookupError:
        pass
    _, err = proc.communicate(timeout=120)
    return proc.returncode, err, after


@pytest.mark.integration
def test_ctrl_c_at_random_moments_from_the_start_exits_130_without_a_traceback(tmp_path):
    sc = _scenario(tmp_path)
    commands = [
        [str(PNEUCOSIM), "check", str(sc)],
        [str(PNEUCOSIM), "run", str(sc), "--out", "OUT", "--quiet"],
    ]
    durations = []
    for argv in commands:  # how long each takes undisturbed: the moments are drawn over that span
        t0 = time.perf_counter()
        subprocess.run(
            [a.replace("OUT", str(tmp_path / "probe")) for a in argv], check=True, capture_output=True
        )
        durations.append(time.perf_counter() - t0)
    rng = random.Random(20261216)
    tries = []
    for k in range(TRIES):
        i = k % len(commands)
        argv = [a.replace("OUT", str(tmp_path / f"out-{k}")) for a in commands[i]]
        tries.append((argv, rng.uniform(0.0, 0.9 * durations[i])))
    with concurrent.futures.ThreadPoolExecutor(max_workers=2) as pool:
        results = list(pool.map(lambda a: _once(*a), tries))
    startup, finished = [], []
    for (argv, _), (code, err, after) in zip(tries, results):
        where = f"{' '.join(argv[1:2])} after {after * 1e3:.0f} ms: exit {code}\n{err[-3000:]}"
        assert not OURS.search(err), f"a traceback in pneucosim's code: {where}"
        if "Traceback" in err:  # the interpreter's own start-up, before the package's first line
            assert "<frozen site>" in err or "from pneucosim" in err, where
            startup.append(after)
            continue
        if code == 0:
            finished.append(after)  # done before the signal came
            continue
        assert code in (130, -signal.SIGINT), where
        if code == 130:  # (a SIGINT death, -2, has nothing to say: it came before any handler)
            assert all(line.startswith("pneucosim") for line in err.strip().splitlines()), where
    print(f"\n{TRIES} signals: {len(startup)} in the interpreter's start-up, {len(finished)} after the end")
    assert len(finished) <= TRIES // 5, "the moments should fall inside the commands"
    if _env_blocks_signals():  # the launcher holds the start-up's signals back: none may reach Python's
        assert not startup, f"{len(startup)} tracebacks of the interpreter's start-up, at {startup} s"


def _env_blocks_signals() -> bool:
    """Whether this machine's ``env`` has ``--block-signal`` (GNU coreutils 9.0 and later), as the launcher asks."""
    return subprocess.run(["env", "--block-signal=INT", "true"], capture_output=True).returncode == 0


def test_the_launcher_blocks_the_signals_until_the_package_holds_them(tmp_path):
    """The mask the Python command starts with, and the one it runs with once the package is imported."""
    if not _env_blocks_signals():
        pytest.skip("this env has no --block-signal (GNU coreutils 9.0): the launcher starts unblocked")
    probe = tmp_path / "pneucosim-cli"  # beside a copy of the launcher, in place of the console script
    probe.write_text(f"#!{sys.executable}\n"
                     "import signal, sys\n"
                     "before = sorted(map(int, signal.pthread_sigmask(signal.SIG_BLOCK, [])))\n"
                     "import pneucosim\n"
                     "after = sorted(map(int, signal.pthread_sigmask(signal.SIG_BLOCK, [])))\n"
                     "print(before, after, signal.getsignal(signal.SIGINT) is pneucosim._leave_at_once)\n")  # fmt: skip
    probe.chmod(0o755)
    launcher = tmp_path / "pneucosim"
    launcher.write_bytes((ROOT / "orchestrator" / "bin" / "pneucosim").read_bytes())
    launcher.chmod(0o755)
    out = subprocess.run([str(launcher)], capture_output=True, text=True, check=True).stdout
    assert out == "[1, 2, 15] [] True\n", out
