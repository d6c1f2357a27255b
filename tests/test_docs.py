"""The README's generated parts are current: FMU interface tables and the paper comparison."""

from __future__ import annotations

from pathlib import Path

import pytest
from pneucosim.orchestrator import compare, docs, scenario

pytestmark = pytest.mark.integration
ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"


def test_readme_fmu_tables_match_the_fmus(fmu_dir):
    text = README.read_text()
    assert docs.render(text, fmu_dir) == text, "run: python -m pneucosim.orchestrator.docs README.md"


def test_compare_writes_five_variants_and_the_readme_table_is_current(tmp_path):
    sc = scenario.load(ROOT / "scenarios" / "paper-sine.toml")
    result = compare.compare(sc)
    files = compare.write(result, tmp_path)
    names = {f.name for f in files}
    assert {
        "comparison.md",
        "comparison.json",
        "compare_displacement.png",
        "compare_acceleration.png",
        "compare_rsd.png",
        "compare_rtf.png",
        "compare_voltage.png",
    } <= names
    assert list(result["variants"]) == list(compare.VARIANTS) and list(result["reference"]) == list(
        compare.VARIANTS
    )
    text = README.read_text()
    assert compare.render_readme(text, result) == text, (
        "run: pneucosim compare scenarios/paper-sine.toml --readme README.md"
    )
