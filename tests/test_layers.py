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
        if not p.name.endswith("_fmu.py")
        and p.name
        not in ("slavebase.py", "builder.py", "documentation.py", "layout.py", "native_build.py", "units.py")
    ]
    + list((ROOT / "controller").glob("*.py"))
)
FMI_PACKAGES = {"pythonfmu", "fmpy", "libcosimpy", "ctypes"}


def _qualified(path: Path) -> list[str]:
    """The installed module name of a file of the package: ``fmus/plant.py`` -> ``pneucosim.fmus.plant``;
    ``api/`` is the package ``pneucosim`` itself (``api/results.py`` -> ``pneucosim.results``)."""
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    parts = ["pneucosim", *(parts[1:] if parts[0] == "api" else parts)]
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


PACKAGE = sorted(p for d in ("api", "fmus", "controller", "orchestrator") for p in (ROOT / d).rglob("*.py"))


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


@pytest.mark.parametrize(
    "path", sorted((ROOT / "orchestrator").rglob("*.py")), ids=lambda p: p.relative_to(ROOT).as_posix()
)
def test_orchestrator_never_imports_pythonfmu(path):
    assert "pythonfmu" not in _imports(path)


def test_fmu_scripts_and_classes_are_unique():
    scripts = sorted((ROOT / "fmus").glob("*_fmu.py"))
    classes = []
    for s in scripts:
        tree = ast.parse(s.read_text())
        classes += [n.name for n in tree.body if isinstance(n, ast.ClassDef)]
    assert len(set(classes)) == len(classes) == len(scripts)


# ---- floors: each module imports only its own floor and those below ------------------------------------
#: numerics kernel -> models and controller -> FMU wrappers and builder -> engine (generic) -> studies -> API
#: -> CLI
FLOORS = {
    "kernel": ["fmus/__init__.py", "fmus/validation.py", "fmus/integrators.py", "fmus/native/*.py"],
    "models": ["fmus/plant.py", "fmus/valve.py", "fmus/road.py", "controller/*.py"],
    "wrappers": [
        "fmus/slavebase.py",
        "fmus/*_fmu.py",
        "fmus/builder.py",
        "fmus/documentation.py",
        "fmus/layout.py",  # the C layout of both kinds of FMU, from the models and the wrappers
        "fmus/native_build.py",  # the native FMUs
        "fmus/units.py",  # the units of the model descriptions
    ],
    "engine": ["orchestrator/__init__.py", "orchestrator/engine/*.py"],
    "studies": ["orchestrator/studies/*.py"],
    "api": ["api/*.py"],  # the package `pneucosim` itself: the Python API over the studies
    "cli": [
        "orchestrator/*.py"
    ],  # what is left at the top of orchestrator/: cli.py and its commands, over the API
}
ORDER = list(FLOORS)


def _floor_of() -> dict:
    out = {}
    for floor, patterns in FLOORS.items():
        for pattern in patterns:
            for p in ROOT.glob(pattern):
                out.setdefault(p.relative_to(ROOT).as_posix(), floor)
    return out


FLOOR_OF = _floor_of()


def _targets(path: Path) -> set[str]:
    """The package's files ``path`` imports (relative imports resolved to files)."""
    here = _qualified(path)[1:]
    package = here if path.name == "__init__.py" else here[:-1]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if not (isinstance(node, ast.ImportFrom) and node.level):
            continue
        base = package[: len(package) - node.level + 1] + (node.module.split(".") if node.module else [])
        for alias in node.names:
            for parts in (base + [alias.name], base):
                name = "/".join(parts)
                candidates = (f"{name}.py", f"{name}/__init__.py", f"api/{name}.py")  # api/: pneucosim's own
                hit = next((f for f in candidates if f in FLOOR_OF), None)
                if hit:
                    out.add(hit)
                    break
    return out


def test_every_module_has_a_floor():
    files = {p.relative_to(ROOT).as_posix() for d in ("api", "fmus", "controller", "orchestrator")
             for p in (ROOT / d).rglob("*.py") if "build" not in p.relative_to(ROOT).parts}  # fmt: skip
    assert files == set(FLOOR_OF), sorted(files ^ set(FLOOR_OF))


@pytest.mark.parametrize("module", sorted(FLOOR_OF))
def test_every_module_imports_only_its_floor_and_below(module):
    floor = ORDER.index(FLOOR_OF[module])
    up = sorted(t for t in _targets(ROOT / module) if ORDER.index(FLOOR_OF[t]) > floor)
    assert not up, f"{module} ({FLOOR_OF[module]}) imports from above: {up}"


@pytest.mark.parametrize("module", sorted(m for m, f in FLOOR_OF.items() if f == "engine"))
def test_the_engine_imports_nothing_of_the_models(module):
    """The engine knows nothing of suspensions: it imports only the engine (tests/test_engine.py runs it on
    FMUs that are not pneucosim's)."""
    foreign = sorted(t for t in _targets(ROOT / module) if FLOOR_OF[t] != "engine")
    assert not foreign, f"{module} imports {foreign}"
