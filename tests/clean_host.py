"""Clean hosts: Python environments where pneucosim is not installed and the checkout cannot be imported, so a
test sees exactly what the FMUs ship (inside the project's editable venv, setuptools' finder would quietly serve
any module an FMU forgot from the checkout).

A host is a venv made with ``python -m venv`` and filled from the package index with the versions pinned in
``constraints.txt``; it is kept between test sessions in ``~/.cache/pneucosim-test-hosts/`` (or
``$PNEUCOSIM_HOST_CACHE``) under a key of its interpreter, its packages and the pins, and made anew when any
of them changes. Jobs run in it as ``python -I tests/host_script.py``, from a scratch working directory.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LOCK = ROOT / "constraints.txt"
SCRIPT = Path(__file__).resolve().parent / "host_script.py"
CACHE = Path(os.environ.get("PNEUCOSIM_HOST_CACHE", Path.home() / ".cache" / "pneucosim-test-hosts"))


class HostError(RuntimeError):
    """A clean host could not be made or a job in it failed."""


@dataclass(frozen=True)
class Host:
    python: Path

    def run(self, job: str, request: dict, tmp: Path, *, timeout: float = 600) -> dict:
        """Run ``host_script.JOBS[job](request)`` in this host and return its answer."""
        tmp.mkdir(parents=True, exist_ok=True)
        req, res = tmp / f"{job}-request.json", tmp / f"{job}-result.json"
        req.write_text(json.dumps(request))
        proc = self.python_run([str(SCRIPT), job, str(req), str(res)], cwd=tmp, timeout=timeout)
        if proc.returncode != 0:
            raise HostError(f"{job} in {self.python} exited {proc.returncode}:\n{proc.stderr[-4000:]}")
        return json.loads(res.read_text())

    def python_run(self, args: list[str], *, cwd: Path, timeout: float = 600) -> subprocess.CompletedProcess:
        """``python -I ARGS`` in this host, with none of this process's Python environment variables."""
        return self.command_run(str(self.python), ["-I", *args], cwd=cwd, timeout=timeout)

    def command_run(self, command: str, args: list[str], *, cwd: Path, timeout: float = 600):
        """The command ``command`` of this host's ``bin/`` (or a path) with ``args``, in the same environment."""
        env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON") and k != "VIRTUAL_ENV"}
        return subprocess.run(
            [str(self.python.parent / command), *args], cwd=cwd, env=env, capture_output=True, text=True,
            timeout=timeout,
        )  # fmt: skip


def _pins(packages: tuple[str, ...]) -> str:
    return LOCK.read_text() + "\n".join(packages)


def interpreter(version: str) -> Path | None:
    """A CPython ``version`` (``"3.12"``) of this machine that runs: one of pyenv's, or on PATH (pyenv's shims
    are on PATH for every version but run only the selected ones)."""
    pyenv = Path(os.environ.get("PYENV_ROOT", Path.home() / ".pyenv")) / "versions"
    candidates = sorted(pyenv.glob(f"{version}.*/bin/python{version}")) if pyenv.is_dir() else []
    found = shutil.which(f"python{version}")
    for python in [*reversed(candidates), *([Path(found)] if found else [])]:
        probe = subprocess.run([str(python), "-c", "import sys"], capture_output=True, timeout=60)
        if probe.returncode == 0:
            return python
    return None


def make(name: str, packages: tuple[str, ...], *, python: Path | None = None, project: bool = False) -> Host:
    """The clean host ``name`` with ``packages`` (pinned by ``constraints.txt``), made or taken from the cache.

    ``project=True`` also installs pneucosim itself from the checkout as a user would (``pip install .``,
    a regular wheel, no editable finder); that layer is redone whenever the package sources change.
    """
    python = Path(python or sys.executable)
    version = subprocess.run(
        [str(python), "-c", "import sys; print(sys.version)"], capture_output=True, text=True, check=True
    ).stdout.strip()
    key = hashlib.sha256(f"{python}\n{version}\n{_pins(packages)}".encode()).hexdigest()[:16]
    folder = CACHE / f"{name}-{key}"
    if not (folder / "ready").exists():
        _create(folder, python, packages)
    host = Host(folder / "bin" / "python")
    if project:
        _install_project(folder, host)
    return host


def _create(folder: Path, python: Path, packages: tuple[str, ...]) -> None:
    """Make the venv; ``ready`` is written last, so a host left half-made by an interrupted session is redone."""
    shutil.rmtree(folder, ignore_errors=True)
    steps = [
        [str(python), "-m", "venv", str(folder)],
        [str(folder / "bin" / "python"), "-m", "pip", "install", "--quiet", "-c", str(LOCK), *packages],
    ]
    for cmd in steps:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
        if proc.returncode != 0:
            raise HostError(f"making the clean host {folder.name}: {' '.join(cmd)}\n{proc.stderr[-4000:]}")
    (folder / "ready").write_text(_pins(packages))


def _source_digest() -> str:
    h = hashlib.sha256()
    for d in ("api", "fmus", "controller", "orchestrator"):
        for p in sorted((ROOT / d).rglob("*")):
            if p.is_file() and "__pycache__" not in p.parts and "build" not in p.relative_to(ROOT).parts:
                h.update(p.relative_to(ROOT).as_posix().encode() + p.read_bytes())
    h.update((ROOT / "pyproject.toml").read_bytes())
    return h.hexdigest()


def _install_project(folder: Path, host: Host) -> None:
    digest = _source_digest()
    stamp = folder / "project"
    if stamp.exists() and stamp.read_text() == digest:
        return
    proc = subprocess.run(
        [str(host.python), "-m", "pip", "install", "--quiet", "--no-deps", "--force-reinstall", str(ROOT)],
        capture_output=True,
        text=True,
        timeout=900,
    )
    if proc.returncode != 0:
        raise HostError(f"pip install . into {folder.name} failed:\n{proc.stderr[-4000:]}")
    stamp.write_text(digest)
