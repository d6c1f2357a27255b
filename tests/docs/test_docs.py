"""The documentation is current and self-contained: the generated FMU tables (docs/fmus.md) and paper
comparison (docs/results.md) match what the code produces, every relative link resolves inside the
repository, nothing links outside it, and the README stays a short first page."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from pneucosim.orchestrator.engine import scenario
from pneucosim.orchestrator.studies import compare, docs

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
FMU_PAGE = ROOT / docs.DEFAULT_PAGE
RESULTS_PAGE = ROOT / "docs" / "results.md"
PAGES = [README, *sorted((ROOT / "docs").glob("*.md"))]
README_MAX_LINES = 160

#: [text](target) and ![alt](target); the target up to whitespace or ")"
LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
CODE = re.compile(r"```.*?```|`[^`\n]*`", re.S)


def _links(text: str) -> list[str]:
    return LINK.findall(CODE.sub("", text))


def _anchors(text: str) -> set[str]:
    """GitHub-style anchors of the Markdown headings in ``text``."""
    out = set()
    for heading in re.findall(r"^#{1,6}\s+(.+?)\s*#*\s*$", CODE.sub("", text), flags=re.M):
        slug = re.sub(r"[^\w\- ]", "", heading.replace("`", "").strip().lower()).replace(" ", "-")
        out.add(slug)
    return out


@pytest.mark.integration
def test_fmu_tables_match_the_fmus(fmu_dir):
    text = FMU_PAGE.read_text()
    assert "<!-- fmu:" in text
    assert docs.render(text, fmu_dir) == text, (
        f"run: python -m pneucosim.orchestrator.studies.docs {docs.DEFAULT_PAGE}"
    )


def test_every_fmu_has_its_generated_block_on_the_fmu_page_and_nowhere_else():
    text = FMU_PAGE.read_text()
    models = re.findall(r"<!-- fmu:(\w+):begin -->", text)
    assert sorted(models) == sorted(
        ["PneumaticQuarterCar", "ProportionalValve", "RoadProfile", "AdaptiveFuzzyController"]
    )
    for page in PAGES:
        if page != FMU_PAGE:
            assert "<!-- fmu:" not in page.read_text(), f"{page.relative_to(ROOT)} holds an FMU block"


@pytest.mark.integration
def test_compare_writes_five_variants_and_the_results_page_is_current(tmp_path):
    sc = scenario.load(ROOT / "scenarios" / "paper-sine.toml")
    result = compare.compare(
        sc, tuned=[ROOT / "scenarios" / f"paper-sine-{t}.toml" for t in ("tuned", "lqr-tuned")]
    )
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
    rows = [*compare.VARIANTS, "tuned", "lqr_tuned"]
    assert list(result["variants"]) == rows and list(result["reference"]) == rows
    text = RESULTS_PAGE.read_text()
    assert compare.render_readme(text, result) == text, (
        "run: pneucosim compare scenarios/paper-sine.toml --tuned scenarios/paper-sine-tuned.toml "
        "--tuned scenarios/paper-sine-lqr-tuned.toml --readme docs/results.md"
    )


@pytest.mark.integration
def test_the_agreement_of_every_shipped_scenario_is_current():
    from pneucosim.orchestrator.studies import agreement

    text = RESULTS_PAGE.read_text()
    assert agreement.render(text, agreement.measure_all(ROOT)) == text, (
        "run: python -m pneucosim.orchestrator.studies.agreement docs/results.md"
    )


@pytest.mark.integration
def test_a_row_of_the_road_set_table_is_current():
    """One row of docs/tuning.md's road-set table recomputed (the whole table takes minutes: its script)."""
    from pneucosim.orchestrator.studies import road_table

    rows = road_table.measure_all(ROOT, only={"sine 2 Hz"})
    block = road_table.BLOCK.search((ROOT / "docs" / "tuning.md").read_text()).group(0)
    assert road_table.row("sine 2 Hz", "case", rows[("case", "sine 2 Hz")]) in block.splitlines(), (
        "run: python -m pneucosim.orchestrator.studies.road_table docs/tuning.md"
    )
    assert len(block.splitlines()) == 2 + 2 + len(road_table.cases(ROOT)), "a row per case, and the header"


def test_the_comparison_block_lives_on_the_results_page_only():
    assert "<!-- compare:paper-sine:begin -->" in RESULTS_PAGE.read_text()
    for page in PAGES:
        if page != RESULTS_PAGE:
            assert "<!-- compare:" not in page.read_text(), (
                f"{page.relative_to(ROOT)} holds a comparison block"
            )


def test_readme_is_a_short_first_page():
    n = len(README.read_text().splitlines())
    assert n <= README_MAX_LINES, (
        f"README.md has {n} lines (at most {README_MAX_LINES}): move material to docs/"
    )


def test_the_readme_links_every_docs_page():
    linked = {(README.parent / t.split("#")[0]).resolve() for t in _links(README.read_text())}
    missing = [p.name for p in PAGES[1:] if p.resolve() not in linked]
    assert not missing, f"README.md does not link {missing}"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_nothing_links_outside_the_repository(page):
    text = page.read_text()
    assert not re.search(r"https?://", text), f"{page.relative_to(ROOT)} names a web address"
    for target in _links(text):
        assert not re.match(r"^[a-z][a-z0-9+.-]*:", target, flags=re.I), f"{target}: not a relative link"
        path = target.split("#")[0]
        if path:
            resolved = (page.parent / path).resolve()
            assert resolved.is_relative_to(ROOT), f"{page.relative_to(ROOT)}: {target} leaves the repository"
    assert "shared/spec" not in text and "../shared" not in text


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(page):
    text = page.read_text()
    broken = []
    for target in _links(text):
        path, _, anchor = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        if not dest.exists():
            broken.append(target)
        elif anchor and dest.suffix == ".md" and anchor not in _anchors(dest.read_text()):
            broken.append(target)
    assert not broken, f"{page.relative_to(ROOT)}: broken links {broken}"


def test_performance_tables_are_what_the_recorded_benchmarks_render():
    """The README's and docs/performance.md's tables come from benchmarks/recorded/ (benchmarks/tables.py)."""
    from benchmarks import tables

    data = tables.load()
    for page in tables.PAGES:
        text = page.read_text()
        assert tables.BLOCK.search(text), f"{page.name}: no performance block"
        assert tables.render_page(page, text, data) == text, f"{page.name}: run benchmarks/tables.py"


@pytest.mark.integration
@pytest.mark.slow
def test_the_generated_error_tables_are_current():
    """docs/verification.md's regress tables and docs/coupling.md's --methods tables (errors, no wall times)."""
    from pneucosim.orchestrator.studies import doc_tables

    for page, names in doc_tables.pages(ROOT).items():
        text = page.read_text()
        assert doc_tables.render(text, {n: doc_tables.measure(n, ROOT) for n in names}) == text, (
            f"{page.name}: run python -m pneucosim.orchestrator.studies.doc_tables"
        )


def test_every_generated_error_table_has_its_block():
    from pneucosim.orchestrator.studies import doc_tables

    for page, names in doc_tables.pages(ROOT).items():
        for name in names:
            assert doc_tables.block(name).search(page.read_text()), f"{page.name}: no block {name}"


@pytest.mark.integration
@pytest.mark.slow
def test_the_adaptation_and_start_tables_are_current():
    """docs/tuning.md's adaptation study (live against frozen, |theta_G| against pure leakage, the guard over
    10 s and 30 s) and the start with the valve held: orchestrator/studies/adaptation.py."""
    from pneucosim.orchestrator.studies import adaptation

    page = ROOT / adaptation.PAGE
    text = page.read_text()
    assert adaptation.render(text, adaptation.tables(ROOT)) == text, (
        "run: python -m pneucosim.orchestrator.studies.adaptation"
    )


def test_every_adaptation_table_has_its_block():
    from pneucosim.orchestrator.studies import adaptation

    text = (ROOT / adaptation.PAGE).read_text()
    for name in ("adaptation-rms", "adaptation-theta", "start-cost"):
        assert adaptation.block(name).search(text), f"{adaptation.PAGE}: no block {name}"


def test_every_test_that_shares_a_worker_is_one_that_exists():
    """tests/conftest.py's ``SHARES_WITH`` names tests and files that exist (a renamed test would quietly go back
    to its own worker and compute its study twice)."""
    from tests import conftest

    for test, group in conftest.SHARES_WITH.items():
        file, name = test.split("::")
        assert f"\ndef {name}(" in (ROOT / file).read_text(), f"SHARES_WITH: no test {test}"
        assert (ROOT / group).is_file(), f"SHARES_WITH: no file {group}"
