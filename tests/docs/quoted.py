"""Rewrite the docs' quoted figures to what the code gives: ``python -m tests.docs.quoted [PAGE ...]``.

Each ``<!-- q: EXPR -->`` marker (``test_doc_numbers.py``) is evaluated, and the number just before it is
written again where it no longer matches, in the form it had: its decimals (or significant digits before
an exponent), its sign style (``+``, ``-`` or the Unicode minus). The words around a figure are not
touched: read the diff, since a figure that changed may change what its sentence says.
"""

from __future__ import annotations

import sys
from pathlib import Path

from .test_doc_numbers import MARK, NAMESPACE, NUMBER, PAGES, ROOT, matches


def written(shown: str, value: float) -> str:
    """``value`` written the way ``shown`` is."""
    minus = "−" if "−" in shown else "-"
    text = shown.replace("−", "-")
    plus = text.startswith("+")
    for sep in ("·10^", "e"):
        if sep in text:
            mantissa = text.split(sep)[0].lstrip("+-")
            digits = len(mantissa.replace(".", "").lstrip("0"))
            m, e = f"{abs(value):.{max(digits - 1, 0)}e}".split("e")
            body = f"{m}{sep}{int(e)}" if sep == "·10^" else f"{m}e{int(e):+03d}"
            break
    else:
        decimals = len(text.split(".")[1]) if "." in text else 0
        body = f"{abs(value):.{decimals}f}"
    if value < 0 and float(body.replace("·10^", "e")) != 0:
        return minus + body
    return ("+" if plus else "") + body


def refresh(page: Path) -> list[str]:
    """Rewrite the stale figures of ``page``; what changed, ``where: old -> new``."""
    text = page.read_text()
    changes = []
    for m in reversed(list(MARK.finditer(text))):
        start = max(0, m.start() - 60)
        found = NUMBER.search(text[start : m.start()])
        if not found:
            continue
        shown = found.group(1)
        line = text[: m.start()].count("\n") + 1
        try:
            value = float(eval(m.group(1), {"__builtins__": {}}, NAMESPACE))
        except Exception as exc:  # a figure the code no longer gives: the words around it must change
            changes.append(f"{page.relative_to(ROOT)}:{line}: {shown} -> no number ({exc}; {m.group(1)})")
            continue
        if matches(shown, value):
            continue
        new = written(shown, value)
        a, b = start + found.start(1), start + found.end(1)
        text = text[:a] + new + text[b:]
        line = text[:a].count("\n") + 1
        changes.append(f"{page.relative_to(ROOT)}:{line}: {shown} -> {new} ({m.group(1)})")
    page.write_text(text)
    return changes


if __name__ == "__main__":
    pages = [Path(p).resolve() for p in sys.argv[1:]] or PAGES
    for p in pages:
        for change in reversed(refresh(p)):
            print(change, flush=True)
