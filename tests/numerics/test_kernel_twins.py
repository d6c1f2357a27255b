"""The names that tie the Python specification to ``fmus/numerics/native/kernels.c`` stay true, both ways.

A Python function that the kernels repeat names its C twin in its docstring (``C twin: ``pnc_...````): every
C function so named is one that ``kernels.c`` defines and the built library exports, and every kernel the
library exports is named by a docstring (or listed in ``ELSEWHERE``). The Python modules ``kernels.c``'s
comments name exist.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest
from pneucosim.fmus.numerics import native

ROOT = Path(__file__).resolve().parents[2]
KERNELS_C = ROOT / "fmus" / "numerics" / "native" / "kernels.c"
#: kernels.c and the parts it includes: one translation unit
KERNELS_SOURCES = sorted(KERNELS_C.parent.glob("kernels*.c"))
PACKAGE = sorted(
    p
    for d in ("api", "fmus", "controller", "orchestrator")
    for p in (ROOT / d).rglob("*.py")
    if "build" not in p.relative_to(ROOT).parts
)
TWIN = re.compile(r"C twin: ``(\w+)``")
#: exported kernels that no docstring names as its twin, and the Python function that calls them instead:
#: the reference's loop right-hand side (its Python twin is ``python_rhs``, beside the call) and its DOP853
#: (scipy's, to rounding: no function of pneucosim's mirrors it)
ELSEWHERE = {
    "pnc_loop_rhs": ("orchestrator/studies/closed_loop.py", "ClosedLoop.rhs"),
    "pnc_reference_dop853": ("orchestrator/studies/closed_loop.py", "ClosedLoop.solve_native"),
}


def _definitions(node, prefix: str = ""):
    """``(qualified name, node)`` of the node's functions and classes, nested ones included."""
    for child in ast.iter_child_nodes(node):
        if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            name = f"{prefix}{child.name}"
            yield name, child
            yield from _definitions(child, f"{name}.")


def _twins() -> dict[str, list[str]]:
    """C function -> the Python modules, classes and functions whose docstrings name it as their C twin."""
    out: dict[str, list[str]] = {}
    for path in PACKAGE:
        tree = ast.parse(path.read_text())
        rel = path.relative_to(ROOT).as_posix()
        for name, node in [("", tree), *_definitions(tree)]:
            for c in TWIN.findall(ast.get_docstring(node) or ""):
                out.setdefault(c, []).append(f"{rel} {name}".strip())
    return out


def _defined_in_c() -> set[str]:
    """The functions ``kernels.c`` defines with external linkage (what the library exports)."""
    return set(re.findall(r"^(?:int|void|double)\s+(pnc_\w+)\s*\(", _kernels_text(), re.M))


def _library():
    try:
        return native.load_verified()[0]
    except native.KernelError as exc:
        pytest.skip(f"the kernels cannot be built here: {exc}")


def _kernels_text() -> str:
    return "\n".join(p.read_text() for p in KERNELS_SOURCES)


def test_kernels_c_includes_each_of_its_parts_once():
    includes = re.findall(r'^#include "(kernels_\w+\.c)"', KERNELS_C.read_text(), re.M)
    assert sorted(includes) == sorted(p.name for p in KERNELS_SOURCES if p != KERNELS_C)
    assert len(set(includes)) == len(includes)


def test_the_loader_declares_what_kernels_c_defines():
    assert _defined_in_c() == set(native.SYMBOLS)


def test_every_named_c_twin_is_a_kernel_the_library_exports():
    twins, lib = _twins(), _library()
    assert twins, "no docstring names a C twin"
    wrong = {c: by for c, by in twins.items() if c not in _defined_in_c() or c not in native.SIGNATURES}
    assert not wrong, f"docstrings name C twins that kernels.c does not define as kernels: {wrong}"
    assert all(hasattr(lib, c) for c in twins)


def test_every_exported_kernel_is_named_by_a_python_docstring():
    twins = _twins()
    unnamed = sorted(set(native.SIGNATURES) - set(twins) - set(ELSEWHERE))
    assert not unnamed, f"no docstring names these kernels as its C twin: {unnamed}"
    named = sorted(set(ELSEWHERE) & set(twins))
    assert not named, f"docstrings name these now ({[twins[c] for c in named]}): drop them from ELSEWHERE"


@pytest.mark.parametrize("kernel", sorted(ELSEWHERE))
def test_the_callers_listed_elsewhere_exist(kernel):
    path, qualname = ELSEWHERE[kernel]
    source = (ROOT / path).read_text()
    assert qualname in dict(_definitions(ast.parse(source))), (kernel, path, qualname)
    assert kernel in source, f"{path} no longer calls {kernel}"


def test_the_python_modules_kernels_c_names_exist():
    named = set(re.findall(r"\b((?:api|fmus|controller|orchestrator)/[\w/]*\w\.py)\b", _kernels_text()))
    assert named
    assert not sorted(m for m in named if not (ROOT / m).is_file())
