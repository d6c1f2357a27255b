"""Every command and snippet of README.md and docs/ is tested against the code.

- Every TOML block is valid TOML, and what it shows is accepted: a scenario fragment merged over
  ``scenarios/paper-sine.toml`` validates; a sweep file passes ``pneucosim check``; a tuning file loads.
- Every command named in the docs, in prose or in a block, a synopsis with placeholders included, names a
  sub-command and options that the parser has, a ``make`` target of the Makefile, a module or a script that
  exists.
- Every page's concrete commands (``sh`` blocks) and Python blocks run as written, in document order, in a
  workspace that holds a copy of ``scenarios/`` (the FMUs are the checkout's) and the files the page tells
  to write (a block after ``<!-- file: PATH -->``): exit 0. Long ones run with a shorter budget
  (``SHORTER``), otherwise as written. The ``make`` targets that are the suite itself (``make test``) or
  reach the network are dry-run; ``make demo`` runs. A benchmark is run with ``--help`` (its figures are
  measured in ``benchmarks/``, never in the suite).
- A command in the prose (a code span) is checked as a synopsis; the prose's regeneration commands
  (``--readme docs/results.md``, ``studies.docs``, ``studies.agreement``) are what the currency tests of
  ``tests/docs/test_docs.py`` compare the pages with.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[2]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
BIN = Path(sys.executable).parent

#: what a long command runs with here instead (regex -> replacement): the same command, a shorter budget
SHORTER = {
    r"--budget \d+": "--budget 4",  # (tune's least)
}
#: the same in the files a page tells to write (a tuning file's budget)
SHORTER_FILES = {
    r"(?m)^budget = \d+": "budget = 4",
}
#: a command word that is a placeholder, not a value: the command is a synopsis (checked, not run)
PLACEHOLDER = re.compile(r"^[A-Z][A-Z0-9_.]*(?:\[,\.\.\.\])?$|^\[|\.\.\.|^<|<[a-z]+>|://host|NAME\[")
#: the ``make`` targets that are the suite or reach the network: dry-run only
DRY_TARGETS = {"test", "quick", "lock", "tools", "baseline", "clean"}


@dataclass
class Block:
    page: Path
    line: int
    kind: str  # "sh", "python", "toml", "" (text)
    text: str
    file: str | None  # ``<!-- file: NAME -->`` just before the block: the file the page tells to write

    @property
    def where(self) -> str:
        return f"{self.page.relative_to(ROOT)}:{self.line}"


def blocks(page: Path) -> list[Block]:
    text = page.read_text()
    out = []
    for m in re.finditer(r"^```(\w*)\n(.*?)^```", text, re.S | re.M):
        before = text[: m.start()].rstrip().splitlines()[-1:] or [""]
        hint = re.match(r"<!-- file: (\S+) -->", before[0])
        out.append(
            Block(page, text[: m.start()].count("\n") + 1, m.group(1), m.group(2), hint and hint.group(1))
        )
    return out


def commands(block: Block) -> list[str]:
    """The command lines of an ``sh`` block: continuations joined, comments dropped."""
    joined = re.sub(r"\\\n\s*", " ", block.text)
    out = []
    for line in joined.splitlines():
        line = re.sub(r"\s+#.*$", "", line).strip()
        if line and not line.startswith("#"):
            out.append(line)
    return out


def inline_commands(page: Path) -> list[tuple[str, str]]:
    """``pneucosim ...``, ``make ...`` and ``python -m ...`` in the prose (code spans outside blocks)."""
    text = re.sub(r"```.*?```", "", page.read_text(), flags=re.S)
    found = []
    for m in re.finditer(r"`((?:pneucosim|make|python -m) [^`]+)`", text):
        found.append((f"{page.relative_to(ROOT)}:{text[: m.start()].count(chr(10)) + 1}", m.group(1)))
    return found


def is_synopsis(words: list[str]) -> bool:
    return any(PLACEHOLDER.search(w) for w in words)


ALL_BLOCKS = [b for p in PAGES for b in blocks(p)]
ALL_COMMANDS = [(b.where, c) for b in ALL_BLOCKS if b.kind == "sh" for c in commands(b)] + [
    c for p in PAGES for c in inline_commands(p)
]


# ---- TOML: valid, and accepted by the code -----------------------------------------------------------
def _scenario_fragment(data: dict, where: str):
    from pneucosim.orchestrator.engine.scenario_file import from_dict

    base = tomllib.loads((ROOT / "scenarios" / "paper-sine.toml").read_text())
    for key, value in data.items():
        if isinstance(value, dict) and isinstance(base.get(key), dict):
            for k, v in value.items():
                base[key][k] = {**base[key][k], **v} if isinstance(v, dict) and k in base[key] else v
        else:
            base[key] = value
    return from_dict(base, ROOT / "scenarios" / "paper-sine.toml")


@pytest.mark.integration  # (the checks read the built FMUs)
@pytest.mark.parametrize("block", [b for b in ALL_BLOCKS if b.kind == "toml"], ids=lambda b: b.where)
def test_every_toml_block_is_valid_and_accepted(block, tmp_path):
    data = tomllib.loads(block.text)  # a TOMLDecodeError fails the test with the line
    if "base" not in data:  # a scenario, or part of one
        if "algorithm" in data:  # the body of a [master] table, shown without its header
            data = {"master": data}
        _scenario_fragment(data, block.where)
        return
    path = _workspace(tmp_path) / (block.file or "scenarios/doc-example.toml")
    path.write_text(block.text)
    if "param" in data:  # a tuning file
        from pneucosim.orchestrator.studies import tune

        tune.load(path)
    else:
        proc = _pneucosim(["check", str(path)], tmp_path)
        assert proc.returncode == 0, f"{block.where}: {proc.stdout}{proc.stderr}"


# ---- every command named: a real sub-command, real options ------------------------------------------
def _parser_options() -> dict[str, set[str]]:
    from pneucosim.orchestrator.cli import make_parser

    parser = make_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    out = {"": set(parser._option_string_actions)}
    for name, p in sub.choices.items():
        out[name] = set(p._option_string_actions)
    return out


def _make_targets() -> set[str]:
    return set(re.findall(r"^([\w.-]+):", (ROOT / "Makefile").read_text(), re.M))


def _make_variables() -> set[str]:
    """The variables the Makefile sets (``JOBS ?= auto``): what ``make test JOBS=0`` may override."""
    return set(re.findall(r"^(\w+)\s*[:?+]?=", (ROOT / "Makefile").read_text(), re.M))


def _problems(command: str, options: dict, targets: set) -> list[str]:
    words = shlex.split(command.replace("\\|", "|"))
    head, rest = words[0], words[1:]
    if head.endswith("pneucosim"):
        if not rest:
            return ["no sub-command"]
        if rest[0].startswith("--"):
            return [] if rest[0] in options[""] else [f"{rest[0]}: no such option"]
        if rest[0] not in options:
            return [f"{rest[0]}: no such sub-command"]
        named = {w.split("=")[0] for w in " ".join(rest).replace("[", " ").replace("]", " ").replace("|", " ").split()
                 if w.startswith("--")}  # fmt: skip
        return [f"{rest[0]} {o}: no such option" for o in sorted(named - options[rest[0]])]
    if head == "make":
        variables = _make_variables()
        return [f"make {t}: no such variable" if "=" in t else f"make {t}: no such target"
                for t in rest if (t.split("=")[0] not in variables if "=" in t else t not in targets)]  # fmt: skip
    if head.startswith("python") or head.endswith("/python"):
        if rest[:1] == ["-m"]:
            import importlib.util

            return [] if importlib.util.find_spec(rest[1]) else [f"{rest[1]}: no such module"]
        if rest and rest[0].endswith(".py"):
            return [] if (ROOT / rest[0]).is_file() else [f"{rest[0]}: no such script"]
    return []


def test_every_command_the_docs_name_exists_with_its_options():
    options, targets = _parser_options(), _make_targets()
    bad = [f"{where}: `{cmd}`: {p}" for where, cmd in ALL_COMMANDS for p in _problems(cmd, options, targets)]
    assert not bad, "\n".join(bad)


def test_the_check_of_commands_catches_a_wrong_option():
    options, targets = _parser_options(), _make_targets()
    assert _problems("pneucosim run SCENARIO --outdir DIR", options, targets)
    assert _problems("pneucosim runs x.toml", options, targets)
    assert _problems("make deemo", options, targets)
    assert not _problems("pneucosim tune SCENARIO --params NAME[,...] [--budget N]", options, targets)


# ---- every page runs as written ---------------------------------------------------------------------
def _workspace(tmp: Path) -> Path:
    """A copy of ``scenarios/`` beside links to the checkout's ``fmus/`` (its built FMUs) and
    ``benchmarks/``: the pages' relative paths resolve, and what they write stays here."""
    shutil.copytree(ROOT / "scenarios", tmp / "scenarios")
    for name in ("fmus", "benchmarks", "docs"):
        (tmp / name).symlink_to(ROOT / name)
    return tmp


def _env(tmp: Path) -> dict:
    return {**os.environ, "PATH": f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}", "MPLBACKEND": "Agg",
            "TMPDIR": str(tmp)}  # fmt: skip


def _pneucosim(argv: list[str], cwd: Path, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / "pneucosim"), *argv], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout, env=_env(cwd))  # fmt: skip


def _as_run_here(command: str) -> tuple[list[str] | None, Path | None]:
    """The command line as this test runs it, and where (None: a synopsis, checked above, not run)."""
    for pattern, replacement in SHORTER.items():
        command = re.sub(pattern, replacement, command)
    words = shlex.split(command)
    if is_synopsis(words):
        return None, None
    if words[0] == "make":
        dry = [t for t in words[1:] if t in DRY_TARGETS]
        return (["make", "-n", *words[1:]] if dry else words), ROOT
    if words[0].endswith("/python") and words[1].startswith("benchmarks/"):
        return [
            sys.executable,
            words[1],
            "--help",
        ], None  # a benchmark: it exists and parses (docs/performance.md)
    if words[0] == "pneucosim":
        words[0] = str(BIN / "pneucosim")
    return words, None


def _runnable(page: Path) -> list[Block]:
    return [b for b in blocks(page) if b.kind in ("sh", "python")]


RUNNABLE = [p for p in PAGES if _runnable(p)]


@pytest.mark.integration
@pytest.mark.slow
@pytest.mark.parametrize("page", RUNNABLE, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_page_runs_as_written(page, tmp_path):
    """The page's commands in order, then its Python blocks as one script (they build on each other, and
    on what the commands wrote: docs/verification.md's libcosim example reads the SSP its command wrote)."""
    work = _workspace(tmp_path)
    for block in blocks(page):  # the files the page tells to write, first
        if block.file:
            text = block.text
            for pattern, replacement in SHORTER_FILES.items():
                text = re.sub(pattern, replacement, text)
            (work / block.file).write_text(text)
    ran = 0
    for block in (b for b in _runnable(page) if b.kind == "sh"):
        for command in commands(block):
            argv, cwd = _as_run_here(command)
            if argv is None:
                continue
            proc = subprocess.run(argv, cwd=cwd or work, capture_output=True, text=True, timeout=900,
                                  env=_env(work))  # fmt: skip
            assert proc.returncode == 0, (
                f"{block.where}: `{command}`:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
            )
            ran += 1
    python = [b for b in _runnable(page) if b.kind == "python"]
    if python:
        script = work / "snippets.py"
        script.write_text("\n".join(b.text for b in python))
        proc = subprocess.run([sys.executable, str(script)], cwd=work, capture_output=True, text=True,
                              timeout=900, env=_env(work))  # fmt: skip
        where = ", ".join(b.where for b in python)
        assert proc.returncode == 0, f"{where}:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
        ran += 1
    assert ran, f"{page.relative_to(ROOT)}: nothing ran"


def _python_api_snippets() -> str:
    """docs/python-api.md's Python blocks, in order: one script (they build on each other)."""
    return "\n".join(b.text for b in blocks(ROOT / "docs" / "python-api.md") if b.kind == "python")


def test_the_python_api_page_has_its_examples():
    text = _python_api_snippets()
    for call in ("pneucosim.run(", "pneucosim.read_run(", ".to_frame()", "r.signals", "r.metrics"):
        assert call in text, call
