"""Layer boundaries, checked by reading imports: pure models know nothing of FMI; the orchestrator never
imports pythonfmu."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PURE = sorted(
    [
        p
        for p in (ROOT / "fmus").glob("*.py")
        if not p.name.endswith("_fmu.py") and p.name not in ("slavebase.py", "builder.py")
    ]
    + list((ROOT / "controller").glob("*.py"))
)
FMI_PACKAGES = {"pythonfmu", "fmpy", "libcosimpy", "ctypes"}


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module.split(".")[0])
    return names


@pytest.mark.parametrize("path", PURE, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_pure_modules_know_nothing_of_fmi(path):
    allowed = {
        "__future__",
        "math",
        "operator",
        "dataclasses",
        "collections",
        "typing",
        "numpy",
        "scipy",
        "fmus",
        "controller",
        "cmath",
        "functools",
    }
    assert _imports(path) <= allowed, _imports(path) - allowed


@pytest.mark.parametrize("path", sorted((ROOT / "orchestrator").glob("*.py")), ids=lambda p: p.name)
def test_orchestrator_never_imports_pythonfmu(path):
    assert "pythonfmu" not in _imports(path)


def test_fmu_scripts_and_classes_are_unique():
    scripts = sorted((ROOT / "fmus").glob("*_fmu.py"))
    classes = []
    for s in scripts:
        tree = ast.parse(s.read_text())
        classes += [n.name for n in tree.body if isinstance(n, ast.ClassDef)]
    assert len(set(classes)) == len(classes) == len(scripts)
