"""Generated parts of the documentation: each FMU's inputs, outputs and parameters, read from the built FMUs'
model descriptions (so the documentation is the interface). ``python -m pneucosim.orchestrator.studies.docs
[docs/fmus.md]`` rewrites every ``<!-- fmu:<Model>:begin -->`` ... ``<!-- fmu:<Model>:end -->`` block of that
page (default ``docs/fmus.md``); a test checks they are current."""

from __future__ import annotations

import re
import sys
from pathlib import Path

from fmpy import read_model_description


def fmu_table(path: Path) -> str:
    md = read_model_description(str(path))
    lines = []
    for causality, title in (("input", "Inputs"), ("output", "Outputs"), ("parameter", "Parameters")):
        rows = [v for v in md.modelVariables if v.causality == causality]
        if not rows:
            continue
        lines += [
            f"**{title}**",
            "",
            "| name | type | " + ("default | " if causality != "output" else "") + "description |",
            "|---|---|" + ("---|" if causality != "output" else "") + "---|",
        ]
        for v in rows:
            start = "" if causality == "output" else f" {v.start} |"
            lines.append(f"| `{v.name}` | {v.type} |{start} {v.description} |")
        lines.append("")
    return "\n".join(lines).rstrip()


def render(text: str, fmu_dir: Path) -> str:
    """``text`` with every FMU block regenerated from the FMUs in ``fmu_dir``."""

    def repl(m):
        model = m.group(1)
        return f"<!-- fmu:{model}:begin -->\n{fmu_table(fmu_dir / f'{model}.fmu')}\n<!-- fmu:{model}:end -->"

    return re.sub(r"<!-- fmu:(\w+):begin -->.*?<!-- fmu:\1:end -->", repl, text, flags=re.S)


#: the page that holds the FMU blocks, relative to the repository root
DEFAULT_PAGE = "docs/fmus.md"


def update(page: Path, fmu_dir: Path) -> bool:
    """Regenerate the FMU blocks of ``page``; return True if it changed."""
    text = page.read_text()
    new = render(text, fmu_dir)
    if new != text:
        page.write_text(new)
    return new != text


if __name__ == "__main__":
    from ...fmus.wrappers import builder

    fmus, _ = builder.ensure_built()
    print(
        "updated"
        if update(Path(sys.argv[1] if len(sys.argv) > 1 else DEFAULT_PAGE), builder.DEFAULT_OUT)
        else "unchanged"
    )
