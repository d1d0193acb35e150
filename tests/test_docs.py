"""The documents quote the committed results: README's and FINDINGS' quality tables and README's
status sentence must match the benchmark files they cite, so that a rerun that changes a number
fails here until the prose is updated with it."""

import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"
DOCUMENTS = [ROOT / "README.md", ROOT / "experiments" / "FINDINGS.md"]
QUALITY_HEADER = "| | n1 | n2 | n3 | nicolo_n2 (real) | sharp_sphere_n3 (real) |"
COUNTS = {"no": 0, "one": 1, "two": 2, "three": 3, "four": 4, "five": 5, "all six": 6}


def bar_rows(name: str) -> dict:
    """The bars of a bench_quality result, keyed as the table's columns."""
    rows = json.loads((RESULTS / name).read_text())["rows"]
    bars = {}
    for row in rows:
        if row["metric"] == "bar_fresh_vs_best_baseline":
            bars[row["level"]] = row
        elif row["metric"] == "bar_real_pair_vs_every_baseline":
            bars[f"{row['mesh']}_{row['level']}"] = row
        elif row["metric"] == "bar_paper_n2_meshes":
            bars["paper_n2"] = row
    return bars


def quality_table_rows(document: Path) -> list[tuple[str, list[float]]]:
    """``(row label, five numbers)`` for each row of the document's quality tables."""
    lines = document.read_text().splitlines()
    rows = []
    for start, line in enumerate(lines):
        if line.strip() != QUALITY_HEADER:
            continue
        for row in lines[start + 2:]:
            if not row.startswith("|"):
                break
            cells = [cell.strip().strip("*") for cell in row.strip().strip("|").split("|")]
            rows.append((cells[0], [float(cell) for cell in cells[1:]]))
    return rows


def cited_quality_file(label: str) -> str | None:
    files = re.findall(r"`(quality[\w]*\.json)`", label)
    return files[0] if len(files) == 1 else None


@pytest.mark.parametrize("document", DOCUMENTS, ids=lambda path: path.name)
def test_quality_tables_match_the_files_they_cite(document):
    rows = quality_table_rows(document)
    assert rows, f"{document.name} has no quality table"
    checked = 0
    for label, numbers in rows:
        name = cited_quality_file(label)
        if name is None:
            continue
        bars = bar_rows(name)
        expected = [bars[key]["value"] for key in ("n1", "n2", "n3", "nicolo_n2", "sharp_sphere_n3")]
        assert numbers == pytest.approx(expected, abs=0.0051), f"{document.name}: the row citing {name}"
        checked += 1
    assert checked >= 3, f"{document.name}: only {checked} rows cite a quality file"


def test_readme_baseline_row_matches_the_bars():
    rows = dict(quality_table_rows(ROOT / "README.md"))
    baseline = next(numbers for label, numbers in rows.items() if label.startswith("bilateral normal filtering"))
    bars = bar_rows("quality.json")
    expected = [bars[level]["best_baseline_value"] for level in ("n1", "n2", "n3")]
    expected += [bars[pair]["bar"] for pair in ("nicolo_n2", "sharp_sphere_n3")]
    assert baseline == pytest.approx(expected, abs=0.0051)


def test_readme_status_counts_the_bars_met():
    text = " ".join((ROOT / "README.md").read_text().split())
    match = re.search(r"It meets (no|one|two|three|four|five|all six) of the training issue's six quality bars", text)
    assert match, "README's status no longer says how many bars are met"
    bars = bar_rows("quality.json")
    assert len(bars) == 6
    assert COUNTS[match.group(1)] == sum(row["met"] for row in bars.values())
    ratios = re.search(r"error is ([\d.]+) / ([\d.]+) / ([\d.]+) times that of tuned bilateral", text)
    assert ratios, "README's status no longer gives the ratios to the best baseline"
    assert [float(value) for value in ratios.groups()] == pytest.approx(
        [bars[level]["ratio"] for level in ("n1", "n2", "n3")], abs=0.0051)
