"""The figures README.md and docs/results.md quote agree with the generated files they come from.

The registry is tools/doc_figures.py (FIGURES: quoted text and source; TABLES: generator output
that must appear as printed). After regenerating results or benchmarks,
`python tools/doc_figures.py --write` rewrites the quoted values; reread the prose around them.
"""

from __future__ import annotations

import re
import shutil
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))

import doc_figures  # noqa: E402

HINT = ("\n(update the doc, or after a regeneration run `python tools/doc_figures.py --write`; "
        "the registry is tools/doc_figures.py)")


def _report(findings: list[doc_figures.Finding]) -> str:
    return "\n".join(f"{f.doc}: {f.message}" for f in findings) + HINT


def test_every_quoted_figure_matches_its_source() -> None:
    findings = []
    for figure in doc_figures.FIGURES:
        findings += doc_figures.check_figure(figure, (ROOT / figure.doc).read_text())
    assert not findings, f"{len(findings)} quoted figures differ from their sources:\n" + _report(
        findings)


def test_every_generated_table_appears_as_its_generator_prints_it() -> None:
    findings = []
    for table in doc_figures.TABLES:
        findings += doc_figures.check_table(table, (ROOT / table.doc).read_text())
    assert not findings, f"{len(findings)} generated tables differ from the docs:\n" + _report(
        findings)


def test_the_registry_covers_the_headline_sources() -> None:
    """README's headline and the speed figures are checked, not only the results tables."""
    quoted = {(f.doc, type(s).__name__) for f in doc_figures.FIGURES for s in f.sources}
    for needed in (("README.md", "Csv"), ("README.md", "Bench"), ("README.md", "Json"),
                   ("docs/results.md", "Csv"), ("docs/results.md", "Bench")):
        assert needed in quoted, f"no registry figure of {needed[0]} comes from a {needed[1]} source"
    docs = {t.doc for t in doc_figures.TABLES}
    assert "docs/results.md" in docs


@pytest.fixture
def docs_copy(tmp_path: Path) -> Path:
    """The checked docs, copied under tmp_path with the repository's layout."""
    for doc in {item.doc for item in (*doc_figures.FIGURES, *doc_figures.TABLES)}:
        (tmp_path / doc).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(ROOT / doc, tmp_path / doc)
    return tmp_path


def _bumped(number: str) -> str:
    """number one unit higher in its last shown digit ("0.367" -> "0.368")."""
    decimals = len(number.partition(".")[2])
    return f"{float(number) + 10 ** -decimals:.{decimals}f}"


def test_a_stale_figure_and_table_are_named_and_written_back(docs_copy: Path) -> None:
    readme, results = docs_copy / "README.md", docs_copy / "docs" / "results.md"
    original = {p: p.read_text() for p in (readme, results)}
    figure = next(f for f in doc_figures.FIGURES if "s full fit and {} s incremental" in f.text)
    match = re.search(doc_figures.pattern_of(figure.text), original[readme])
    assert match, f"README.md no longer quotes '{figure.text}'"
    quoted = match.group(1)
    readme.write_text(original[readme][:match.start(1)] + _bumped(quoted)
                      + original[readme][match.end(1):])
    anchor = original[results].index("**F@1%** (30000 samples):")
    row = re.compile(r"^\| \*\*mean\*\* \| (\d\.\d+)", re.M).search(original[results], anchor)
    assert row, "docs/results.md's F@1% table has no mean row"
    cell = row.group(1)
    results.write_text(original[results][:row.start(1)] + _bumped(cell)
                       + original[results][row.end(1):])

    findings = doc_figures.check(docs_copy)
    messages = [f"{f.doc}: {f.message}" for f in findings]
    assert len(findings) == 2, messages
    stale_figure = next(m for m in messages if m.startswith("README.md"))
    assert f"quotes {_bumped(quoted)}" in stale_figure and f"gives {quoted}" in stale_figure
    assert "docs/benchmarks.md" in stale_figure
    stale_table = next(m for m in messages if m.startswith("docs/results.md"))
    assert "evaluate.summarise" in stale_table and f"doc:  | **mean** | {_bumped(cell)}" in stale_table
    assert f"made: | **mean** | {cell}" in stale_table

    assert doc_figures.write(findings, docs_copy) == 2
    assert doc_figures.check(docs_copy) == []
    for path, text in original.items():
        assert path.read_text() == text, f"--write did not restore {path.name} exactly"


def test_a_quoted_text_that_is_gone_is_reported_not_skipped(docs_copy: Path) -> None:
    readme = docs_copy / "README.md"
    figure = next(f for f in doc_figures.FIGURES if f.doc == "README.md")
    text = readme.read_text()
    match = re.search(doc_figures.pattern_of(figure.text), text)
    assert match, f"README.md no longer quotes '{figure.text}'"
    readme.write_text(text[:match.start()] + "(reworded)" + text[match.end():])
    messages = [f.message for f in doc_figures.check(docs_copy)]
    assert any("not found" in m and figure.text in m for m in messages), messages


def test_a_split_reads_only_its_own_rows_of_a_mixed_table() -> None:
    stem = "active_sensor_height_cavities_seed1"  # procedural and real rows in one CSV
    rows = [r for r in doc_figures.csv_rows(stem) if int(r["touches"]) == 10]
    by_split = {s: [float(r["fscore_1pct"]) for r in rows if r["split"] == s]
                for s in ("unseen", "real-test")}
    assert all(by_split.values()), f"{stem}.csv should hold both splits: {sorted(by_split)}"
    for split, values in by_split.items():
        got = doc_figures.Csv(stem, "fscore_1pct", 10, split=split).value()
        assert got == pytest.approx(sum(values) / len(values)), f"{split}: {got} is not its rows' mean"
    whole = doc_figures.Csv(stem, "fscore_1pct", 10).value()
    assert whole == pytest.approx(sum(sum(v) for v in by_split.values()) / len(rows)), (
        "without a split every row counts")
