"""Layer boundaries, checked by reading imports: pure models know nothing of FMI; the orchestrator never
imports pythonfmu."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
#: the models floor, the controller included, and the numerics in Python: pure, nothing of FMI (the
#: compiled kernels' loader, ``fmus/numerics/native``, compiles and caches a C library: nothing of FMI either)
PURE = sorted(p for d in ("fmus/numerics", "fmus/models", "controller") for p in (ROOT / d).glob("*.py"))
FMI_PACKAGES = {"pythonfmu", "fmpy", "libcosimpy", "ctypes"}


def _qualified(path: Path) -> list[str]:
    """The installed module name of a file of the package: ``fmus/models/plant.py`` -> ``pneucosim.fmus.models.plant``;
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
    name of its own (``fmus/wrappers/builder.py``), where ``pneucosim``, ``fmus`` or ``controller`` do not exist."""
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
        "ctypes",  # the compiled kernels (fmus/numerics/native): a C library, not FMI
    }
    assert _imports(path) <= allowed, _imports(path) - allowed


@pytest.mark.parametrize("path", sorted((ROOT / "fmus" / "numerics").rglob("*.py")), ids=lambda p: p.name)
def test_the_numerics_know_nothing_of_fmi(path):
    assert not _imports(path) & (FMI_PACKAGES - {"ctypes"})


@pytest.mark.parametrize(
    "path", sorted((ROOT / "orchestrator").rglob("*.py")), ids=lambda p: p.relative_to(ROOT).as_posix()
)
def test_orchestrator_never_imports_pythonfmu(path):
    assert "pythonfmu" not in _imports(path)


def test_fmu_scripts_and_classes_are_unique():
    scripts = sorted((ROOT / "fmus" / "wrappers").glob("*_fmu.py"))
    classes = []
    for s in scripts:
        tree = ast.parse(s.read_text())
        classes += [n.name for n in tree.body if isinstance(n, ast.ClassDef)]
    assert len(set(classes)) == len(classes) == len(scripts)


# ---- floors: folders, each importing only its own floor and those below ------------------------------
#: numerics -> models (the controller beside them) -> FMU wrappers and builders -> engine (generic) ->
#: studies -> API -> CLI. A floor is a list of folders; a folder holds every module below it.
FLOORS = {
    "numerics": ["fmus/numerics"],
    "models": ["fmus/models", "controller"],
    "wrappers": ["fmus/wrappers"],
    "engine": ["orchestrator/engine"],
    "studies": ["orchestrator/studies"],
    "api": ["api"],  # the package `pneucosim` itself: the Python API over the studies
    "cli": ["orchestrator/cli"],
}
ORDER = list(FLOORS)
#: the packages that only hold floors: each is a docstring, importing nothing
CONTAINERS = ("fmus/__init__.py", "orchestrator/__init__.py")


def _modules(folder: str) -> list[str]:
    return sorted(
        p.relative_to(ROOT).as_posix() for p in (ROOT / folder).rglob("*.py") if "build" not in p.parts
    )


#: module -> the floor folder that holds it
FOLDER_OF = {m: folder for folders in FLOORS.values() for folder in folders for m in _modules(folder)}
FLOOR_OF = {m: floor for floor, folders in FLOORS.items() for folder in folders for m in _modules(folder)}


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
    assert files == set(FLOOR_OF) | set(CONTAINERS), sorted(files ^ (set(FLOOR_OF) | set(CONTAINERS)))


@pytest.mark.parametrize("module", CONTAINERS)
def test_the_packages_above_the_floors_import_nothing(module):
    tree = ast.parse((ROOT / module).read_text())
    assert not [n for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom))]


def _cycles(graph: dict) -> list[list[str]]:
    """The strongly connected components of more than one node, or of one node importing itself (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1 or v in graph.get(v, ()):
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_module_imports_itself_round_a_cycle():
    """No module cycle, imports inside functions included: each module can be read after those it imports."""
    graph = {m: _targets(ROOT / m) - {m} for m in FLOOR_OF}
    assert not _cycles(graph), _cycles(graph)


def test_no_folder_imports_itself_round_a_cycle():
    """No cycle of floor folders (``controller/`` and ``fmus/models/`` share a floor: neither imports the
    other's folder back)."""
    graph = {}
    for m, folder in FOLDER_OF.items():
        graph.setdefault(folder, set()).update(
            FOLDER_OF[t] for t in _targets(ROOT / m) if FOLDER_OF[t] != folder
        )
    assert not _cycles(graph), _cycles(graph)


def test_the_layout_test_sees_the_imports_it_checks():
    """The checks above are only as good as ``_targets``: it must resolve every form of import the package
    uses (a module, a package, a name from a module, across floors)."""
    assert "fmus/numerics/native/__init__.py" in _targets(ROOT / "fmus/models/plant.py")
    assert "fmus/numerics/validation.py" in _targets(ROOT / "controller/params.py")
    assert "controller/__init__.py" in _targets(ROOT / "fmus/wrappers/layout.py")
    assert "api/workflows.py" in _targets(ROOT / "orchestrator/cli/commands.py")


@pytest.mark.parametrize("module", sorted(FLOOR_OF))
def test_every_module_imports_only_its_floor_and_below(module):
    floor = ORDER.index(FLOOR_OF[module])
    up = sorted(t for t in _targets(ROOT / module) if ORDER.index(FLOOR_OF[t]) > floor)
    assert not up, f"{module} ({FLOOR_OF[module]}) imports from above: {up}"


@pytest.mark.parametrize("module", sorted(m for m, f in FLOOR_OF.items() if f == "engine"))
def test_the_engine_imports_nothing_of_the_models(module):
    """The engine knows nothing of suspensions: it imports only the engine (tests/engine/test_engine.py runs it on
    FMUs that are not pneucosim's)."""
    foreign = sorted(t for t in _targets(ROOT / module) if FLOOR_OF[t] != "engine")
    assert not foreign, f"{module} imports {foreign}"


def test_the_tests_mirror_the_floors():
    """``tests/`` has a folder per floor (those with tests of their own), plus ``docs/`` (the docs run as
    written) and ``hosts/`` (clean hosts and third-party tool chains); only this file and helpers sit above."""
    folders = {p.parent.name for p in (ROOT / "tests").glob("*/test_*.py")}
    assert folders <= set(FLOORS) | {"docs", "hosts"}, folders - set(FLOORS) - {"docs", "hosts"}
    assert sorted(p.name for p in (ROOT / "tests").glob("test_*.py")) == ["test_layers.py"]


# ---- sizes and imports inside functions ---------------------------------------------------------------
#: modules that may be longer than MAX_MODULE_LINES, and why
LONG_MODULES = {
    "fmus/numerics/native/dop853_tableau.py": "the DOP853 coefficients: a table of constants, not logic",
}
MAX_MODULE_LINES, MAX_FUNCTION_LINES = 300, 60


@pytest.mark.parametrize("module", sorted(FLOOR_OF))
def test_no_module_or_function_is_too_long_to_read(module):
    text = (ROOT / module).read_text()
    if module not in LONG_MODULES:
        assert text.count("\n") <= MAX_MODULE_LINES, f"{module}: {text.count(chr(10))} lines"
    long = [
        f"{f.name} ({f.end_lineno - f.lineno + 1} lines)"
        for f in ast.walk(ast.parse(text))
        if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef))
        and f.end_lineno - f.lineno + 1 > MAX_FUNCTION_LINES
    ]
    assert not long, f"{module}: {long}"


@pytest.mark.parametrize("module", sorted(FLOOR_OF))
def test_every_import_inside_a_function_says_why(module):
    """An import inside a function is a choice (a heavy module not needed on every path, the command line's
    light start, a module an FMU must not load): a comment on its line, or just above it, says which."""
    lines = (ROOT / module).read_text().splitlines()
    silent = [
        f"{node.lineno}: {lines[node.lineno - 1].strip()}"
        for f in ast.walk(ast.parse("\n".join(lines)))
        if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef))
        for node in ast.walk(f)
        if isinstance(node, (ast.Import, ast.ImportFrom))
        and "#" not in lines[node.lineno - 1]
        and not lines[node.lineno - 2].strip().startswith("#")
    ]
    assert not silent, f"{module}: {silent}"


def _c_functions(text: str) -> list[tuple[str, int]]:
    """``(head, lines)`` of every C function definition of ``text`` (a brace at depth 0 after a head)."""
    lines, out, depth, start = text.splitlines(), [], 0, None
    for i, line in enumerate(lines):
        before = depth
        depth += line.count("{") - line.count("}")
        if before == 0 and depth > 0:
            start = i
            while (
                start
                and lines[start - 1].strip()
                and not lines[start - 1].rstrip().endswith((";", "}", "*/"))
            ):
                start -= 1
        elif before > 0 and depth == 0 and start is not None:
            if "(" in lines[start] and "=" not in lines[start].split("(")[0]:
                out.append((lines[start].strip(), i - start + 1))
            start = None
    return out


C_SOURCES = sorted(p.relative_to(ROOT).as_posix() for ext in ("*.c", "*.h") for p in (ROOT / "fmus").rglob(ext)
                   if "build" not in p.parts)  # fmt: skip


@pytest.mark.parametrize("source", C_SOURCES)
def test_no_c_source_or_function_is_too_long_to_read(source):
    text = (ROOT / source).read_text()
    assert text.count("\n") <= MAX_MODULE_LINES, f"{source}: {text.count(chr(10))} lines"
    long = [f"{head[:60]} ({n} lines)" for head, n in _c_functions(text) if n > MAX_FUNCTION_LINES]
    assert not long, f"{source}: {long}"


def test_the_c_function_reader_finds_the_kernels():
    functions = dict(_c_functions((ROOT / "fmus/numerics/native/kernels_reference.c").read_text()))
    assert any(head.startswith("int pnc_reference_dop853(") for head in functions), list(functions)
