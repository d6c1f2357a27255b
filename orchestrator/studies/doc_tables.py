"""The error tables that docs/verification.md and docs/coupling.md show, generated from runs.

    python -m pneucosim.orchestrator.studies.doc_tables        # from the repository root: rewrite the blocks

Each ``<!-- regress:NAME:begin -->`` ... ``<!-- regress:NAME:end -->`` block of a page is the table of one
study of ``TABLES``: ``pneucosim regress`` (errors of four outputs against the monolithic reference, step by
step, with the observed orders) or ``pneucosim regress --methods`` (fixed-step ZOH, linear extrapolation and
the adaptive step). Wall times are left out: they belong to the machine (docs/performance.md), the errors
are the same on every machine, and ``tests/docs/test_doc_snippets.py`` checks the blocks are current.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

from . import cosim, regress

ROOT = Path(__file__).resolve().parents[2]

#: name -> (page, scenario file, steps [s] or None for its [regress], horizon [s] or None, study)
TABLES = {
    "paper-sine-2s": ("docs/verification.md", "paper-sine.toml", (4e-3, 2e-3, 1e-3, 5e-4), 2.0, "regress"),
    "paper-sine": ("docs/verification.md", "paper-sine.toml", None, None, "regress"),
    "methods-paper-sine": ("docs/coupling.md", "paper-sine.toml", (4e-3, 2e-3, 1e-3), 2.0, "methods"),
    "methods-iso8608-b": ("docs/coupling.md", "iso8608-b-60kmh.toml", (4e-3, 2e-3, 1e-3), 2.0, "methods"),
    "methods-backstepping": (
        "docs/coupling.md",
        "paper-sine-backstepping.toml",
        (4e-3, 2e-3, 1e-3),
        2.0,
        "methods",
    ),  # fmt: skip
}


def block(name: str, prefix: str = "regress:") -> re.Pattern:
    """The ``<!-- PREFIXNAME:begin -->`` ... ``<!-- PREFIXNAME:end -->`` block of a generated table."""
    tag = re.escape(prefix + name)
    return re.compile(rf"(<!-- {tag}:begin -->\n).*?(<!-- {tag}:end -->)", re.S)


def measure(name: str, root: Path = ROOT) -> str:
    """The table of ``TABLES[name]``, measured now."""
    _, path, steps, horizon, study = TABLES[name]
    sc = cosim.load(root / "scenarios" / path)
    settings = regress.settings(sc)
    steps = list(steps or settings.steps)
    sc = sc.with_changes(stop_time=sc.start_time + (horizon or settings.horizon or sc.stop_time))
    if study == "methods":
        return regress.methods_table(regress.methods(sc, steps), wall=False)
    return regress.table(regress.regress(sc, steps), wall=False)


def render(text: str, tables: dict[str, str], prefix: str = "regress:") -> str:
    """``text`` with each block of ``tables`` (name -> table) replaced (every generated page uses this:
    ``studies/adaptation.py`` too, with its own prefix)."""
    for name, table in tables.items():
        pattern = block(name, prefix)
        if not pattern.search(text):
            raise ValueError(f"no <!-- {prefix}{name}:begin --> ... <!-- {prefix}{name}:end --> block")
        text = pattern.sub(lambda m, t=table: m.group(1) + t + "\n" + m.group(2), text)
    return text


def rewrite(page: Path, render_page) -> str:
    """Write ``page`` again as ``render_page(its text)`` where that changes it (every generated page's
    command does): "updated" or "current"."""
    text = page.read_text()
    new = render_page(text)
    if new != text:
        page.write_text(new)
    return "updated" if new != text else "current"


def pages(root: Path = ROOT) -> dict[Path, list[str]]:
    out: dict[Path, list[str]] = {}
    for name, (page, *_) in TABLES.items():
        out.setdefault(root / page, []).append(name)
    return out


def main(argv=None) -> int:
    root = Path.cwd()
    for page, names in pages(root).items():
        said = rewrite(page, lambda text, names=names: render(text, {n: measure(n, root) for n in names}))
        print(f"{page.relative_to(root)}: {said}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
