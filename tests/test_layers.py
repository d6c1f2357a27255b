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
        if not p.name.endswith("_fmu.py") and p.name not in ("slavebase.py", "builder.py", "documentation.py")
    ]
    + list((ROOT / "controller").glob("*.py"))
)
FMI_PACKAGES = {"pythonfmu", "fmpy", "libcosimpy", "ctypes"}


def _qualified(path: Path) -> list[str]:
    """The installed module name of a file of the package: ``fmus/plant.py`` -> ``pneucosim.fmus.plant``."""
    parts = ["pneucosim", *path.relative_to(ROOT).with_suffix("").parts]
    return parts[:-1] if parts[-1] == "__init__" else parts


def _imports(path: Path, *, depth: int = 1) -> set[str]:
    """What ``path`` imports, relative imports resolved; names inside pneucosim are given to ``depth`` levels
    below ``pneucosim`` (``fmus``, ``controller``...), others as their top-level name."""
    tree = ast.parse(path.read_text())
    here = _qualified(path)
    package = here if path.name == "__init__.py" else here[:-1]
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found = [a.name.split(".") for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = (package[: len(package) - node.level + 1] if node.level else []) + (
                node.module.split(".") if node.module else []
            )
            found = [base + [a.name] for a in node.names] if not node.module else [base]
        else:
            continue
        for name in found:
            names.add(".".join(name[1 : 1 + depth]) if name[0] == "pneucosim" and len(name) > 1 else name[0])
    return names


PACKAGE = sorted(p for d in ("fmus", "controller", "orchestrator") for p in (ROOT / d).rglob("*.py"))


@pytest.mark.parametrize("path", PACKAGE, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_package_imports_itself_relatively(path):
    """Inside the package every import of its own modules is relative: an FMU ships them under a package
    name of its own (``fmus/builder.py``), where ``pneucosim``, ``fmus`` or ``controller`` do not exist."""
    tree = ast.parse(path.read_text())
    absolute = [
        a.name
        for node in ast.walk(tree)
        if isinstance(node, ast.Import)
        for a in node.names
        if a.name.split(".")[0] in ("pneucosim", "fmus", "controller", "orchestrator")
    ] + [
        node.module
        for node in ast.walk(tree)
        if isinstance(node, ast.ImportFrom)
        and not node.level
        and node.module.split(".")[0] in ("pneucosim", "fmus", "controller", "orchestrator")
    ]
    assert not absolute, absolute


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
        "ctypes",  # the compiled kernels (fmus/native): a C library, not FMI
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
