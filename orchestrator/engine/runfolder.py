"""Output folders owned by one run (the signals that end a run early are ``stop_signals``'s).

The model (docs/troubleshooting.md says the same to users):

- A command writes into a folder that is **new or empty**. A folder that holds anything else is refused
  (exit 2) unless ``--overwrite``, which clears it first, and only if it is a pneucosim output folder (it holds
  ``metadata.json``, ``cases.jsonl`` or a lock file): pneucosim never empties a folder it did not write.
  A sweep's folder is the exception: re-running the same sweep into it resumes (see ``sweep.py``).
- ``.pneucosim.lock`` holds the owner's process id while the command runs. A second command on the same
  folder refuses (exit 2) while that process lives; the lock of a process that died (``kill -9``) is taken
  over.
- ``metadata.json`` is written first, with ``run.complete = false`` and ``run.status = "running"``, and
  rewritten at the end (``"complete"``, ``"failed"`` or ``"interrupted"``): a reader of the folder alone can
  tell whether the run finished; after ``kill -9`` it still says ``running`` and names the dead process.

A command that a signal interrupts (``stop_signals.Interrupted``) leaves ``run.status = "interrupted"``.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import tempfile
from pathlib import Path

from .errors import ScenarioError
from .stop_signals import Interrupted

LOCK = ".pneucosim.lock"
#: files whose presence marks a folder as written by pneucosim
MARKERS = ("metadata.json", "cases.jsonl", LOCK)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _unwritable(path: Path, *, folder: bool) -> str | None:
    """Why ``path`` (a folder, or a file if not ``folder``) cannot be written, or None."""
    if path.is_symlink() and not path.exists():
        return f"is a symbolic link to {os.readlink(path)!r}, which does not exist"
    if folder and path.exists() and not path.is_dir():
        return "is a file, not a folder"
    if not folder and path.is_dir():
        return "is a folder, not a file"
    existing = next((p for p in [path, *path.parents] if p.exists()), None)
    if existing is not None and not existing.is_dir():
        return f"cannot be made ({existing} is a file)"
    if existing is not None and not os.access(existing, os.W_OK | os.X_OK):
        return f"cannot be written ({existing} is not writable)"
    return None


def check_writable(path: Path, argument: str, *, folder: bool) -> None:
    """Refuse, before any work, a path that cannot be written: exit 2 naming the argument."""
    problem = _unwritable(Path(path), folder=folder)
    if problem:
        raise ScenarioError(argument, [f"{str(path)!r} {problem}"])


def check_output_folder(
    path: Path, argument: str = "--out", *, overwrite: bool = False, markers: tuple = ()
) -> None:
    """Refuse, before any work, an output folder that cannot be this command's: exit 2 with the reason.
    ``markers``: more files that mark a folder as pneucosim's (a resumable command's log)."""
    path = Path(path)
    problem = _unwritable(path, folder=True)
    if problem is None:
        if path.is_dir() and any(path.iterdir()):
            if not overwrite:
                problem = "is not empty (give --overwrite to clear it, or another folder)"
            elif not any((path / m).exists() for m in (*MARKERS, *markers)):
                problem = "is not empty and was not written by pneucosim: --overwrite clears only pneucosim's folders"
    if problem:
        raise ScenarioError(argument, [f"{str(path)!r} {problem}"])


class RunFolder:
    """Own ``path`` for the duration of a command (see the module docstring)."""

    def __init__(
        self,
        path: Path,
        command: str,
        *,
        argument: str = "--out",
        overwrite: bool = False,
        resume: bool = False,
        log: str = "cases.jsonl",
        spec: str | None = None,
        same_spec_only: bool = True,
    ):
        self.path = Path(path)
        self.command, self.argument = command, argument
        self.overwrite, self.resume = overwrite, resume
        self.log = log  #: the file a resumable command appends to (what marks the folder as its own)
        #: a resumable command's specification as a hash (recorded in ``metadata.json``); with
        #: ``same_spec_only`` a folder of another specification is refused, not resumed
        self.spec, self.same_spec_only = spec, same_spec_only
        self._locked = False

    @property
    def metadata(self) -> Path:
        return self.path / "metadata.json"

    def __enter__(self):
        if not self.resume or self.overwrite:
            markers = (self.log,) if self.resume else ()
            check_output_folder(self.path, self.argument, overwrite=self.overwrite, markers=markers)
        else:  # a folder to resume: new, empty, or one that holds what this command wrote
            check_writable(self.path, self.argument, folder=True)
            self._check_resumable()
        self.path.mkdir(parents=True, exist_ok=True)
        self._lock()
        if self.overwrite:
            for p in self.path.iterdir():
                if p.name != LOCK:
                    shutil.rmtree(p) if p.is_dir() and not p.is_symlink() else p.unlink()
        write_json(self.metadata, {"run": self._run("running")})
        return self

    def _check_resumable(self) -> None:
        """A resumable command takes a folder that is new or empty, holds only a lock, or is its own: its
        ``metadata.json`` names this command (and, with ``same_spec_only``, this specification). A folder
        of an older pneucosim (the log, no ``metadata.json``) is its own too."""
        if not self.path.is_dir():
            return
        names = {p.name for p in self.path.iterdir()} - {LOCK}
        if not names:
            return  # a lock alone: whether its owner lives is the lock's question
        where = repr(str(self.path))
        try:
            run = json.loads(self.metadata.read_text())["run"]
            command, spec = run["command"], run.get("spec")
        except FileNotFoundError:
            if self.log in names:
                return
            raise ScenarioError(
                self.argument, [f"{where} is not empty and holds no {self.command} to resume"]
            ) from None
        except (OSError, ValueError, KeyError, TypeError):
            command, spec = None, None
        if command != self.command:
            what = (
                f"the output of `pneucosim {command}`"
                if isinstance(command, str)
                else "no readable metadata.json"
            )
            raise ScenarioError(
                self.argument,
                [f"{where} holds {what}, not a {self.command} to resume (give another folder, or --overwrite "
                 "to clear it)"],
            )  # fmt: skip
        if self.same_spec_only and self.spec is not None and spec != self.spec:
            raise ScenarioError(
                self.argument,
                [f"{where} holds another {self.command}: its specification (a hash of every file and "
                 "setting its results depend on) differs from this one's, so it is not resumed (give "
                 "another folder, or --overwrite to replace it)"],
            )  # fmt: skip

    def _run(self, status: str) -> dict:
        run = {
            "command": self.command,
            "complete": status == "complete",
            "status": status,
            "pid": os.getpid(),
        }
        if self.spec is not None:
            run["spec"] = self.spec
        return run

    def __exit__(self, exc_type, exc, tb):
        try:
            if self._locked:
                self._finish(exc)
        finally:
            if self._locked:
                (self.path / LOCK).unlink(missing_ok=True)
                self._locked = False

    def _finish(self, exc) -> None:
        """Close ``metadata.json`` unless the work did (``cosim``/``reference`` write the full record)."""
        try:
            meta = json.loads(self.metadata.read_text())
        except (OSError, ValueError):
            meta = {}
        run = meta.get("run", {})
        if run.get("status") not in (None, "running"):
            return
        if isinstance(exc, (Interrupted, KeyboardInterrupt)):
            status = "interrupted"
        elif exc is not None:
            status = "failed"
        else:
            status = "complete"
        run = {**run, **self._run(status)}
        if exc is not None:
            run["error"] = str(exc) or type(exc).__name__
        write_json(self.metadata, {**meta, "run": run})

    def _lock(self) -> None:
        lock = self.path / LOCK
        for _ in range(3):
            try:
                fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                try:
                    owner = int(lock.read_text().split()[0])
                except (OSError, ValueError, IndexError):
                    owner = None
                if owner is not None and owner != os.getpid() and _alive(owner):
                    raise ScenarioError(
                        self.argument,
                        [f"{str(self.path)!r} is in use by another pneucosim run (pid {owner})"],
                    ) from None
                lock.unlink(missing_ok=True)  # its owner died: take the folder over
                continue
            with os.fdopen(fd, "w") as f:
                f.write(f"{os.getpid()}\n")
            self._locked = True
            return
        raise ScenarioError(self.argument, [f"{str(self.path)!r}: could not take the lock {LOCK}"])


def write_json(path: Path, data: dict) -> None:
    """Write ``data`` as JSON atomically (a reader sees the old file or the new one, never half of one)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
    tmp.replace(path)


# ---- FMU extraction folders of processes that died ---------------------------------------------------------
EXTRACT_PREFIX = "pneucosim-fmu-"


def extraction_prefix(name: str) -> str:
    """Prefix of an FMU extraction folder: it names the process, so that a later one can prove it dead."""
    return f"{EXTRACT_PREFIX}{os.getpid()}-{name}-"


def remove_dead_extractions(root: Path | None = None) -> list[Path]:
    """Remove the extraction folders in ``root`` (the temp dir) of processes that are no longer alive."""
    root = Path(root or tempfile.gettempdir())
    removed = []
    try:
        entries = list(root.iterdir())
    except OSError:
        return removed
    for p in entries:
        if not p.name.startswith(EXTRACT_PREFIX):
            continue
        pid = p.name[len(EXTRACT_PREFIX) :].split("-", 1)[0]
        if pid.isdigit() and int(pid) != os.getpid() and not _alive(int(pid)):
            try:
                shutil.rmtree(p)
                removed.append(p)
            except OSError as exc:
                if exc.errno != errno.ENOENT:
                    continue
    return removed
