"""README's two tables quote the committed results: every cell of its quality table and of its speed
table must match the result file it comes from, so a rerun that changes a number fails here until
the table is updated with it. Sentences are not checked."""

import json
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest

from benchmarks.quality_bars import LEVELS, PAPER_N2

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"
README = (ROOT / "README.md").read_text()
QUALITY_HEADER = "| method | n1 | n2 | n3 | paper's n2 meshes | nicolo_n2 (real) | sharp_sphere_n3 (real) |"
SPEED_HEADER = "| | 21k faces (sharp_sphere) | 100k faces (carter100K) | 168k faces (iron scan) |"
REAL = ("nicolo_n2", "sharp_sphere_n3")


def table(header: str) -> dict[str, list[float | None]]:
    """``{first cell without bold: [numbers of the other cells, None where empty]}`` of the README
    table under ``header``."""
    lines = README.splitlines()
    assert header in lines, f"README has no table headed {header!r}"
    out = {}
    for line in lines[lines.index(header) + 2:]:
        if not line.startswith("|"):
            break
        cells = [c.strip().strip("*") for c in line.strip("|").split("|")]
        out[cells[0]] = [float(c.split()[0]) if c else None for c in cells[1:]]
    return out


def _rows(name: str) -> list[dict]:
    return json.loads((RESULTS / name).read_text())["rows"]


def model_columns(name: str, metric: str = "angular_error") -> list[float]:
    """The six columns for a ``bench_quality`` file: per level the mean over meshes of each mesh's
    mean over draws, the same at n2 over the paper's meshes, then the two real pairs."""
    per = defaultdict(list)
    for r in _rows(name):
        if r["metric"] == metric:
            per[(r["source"], r["mesh"], r["level"])].append(r["value"])
    levels = [np.mean([np.mean(v) for (s, _, lv), v in per.items() if s == "fresh" and lv == level]) for level in LEVELS]
    paper = np.mean([np.mean(per[("fresh", m, "n2")]) for m in PAPER_N2])
    real = [per[("real", *pair.rsplit("_", 1))][0] for pair in REAL]
    return [*levels, paper, *real]


def baseline_columns(baseline: str, names: set[str]) -> list[float]:
    """The same six columns for a tuned baseline of ``baselines.json``, over the meshes ``names``."""
    per, real = defaultdict(list), {}
    for r in _rows("baselines.json"):
        if r["metric"] != "angular_error" or r["baseline"] != baseline:
            continue
        if r["source"] == "fresh" and r["mesh"] in names:
            per[(r["mesh"], r["level"])].append(r["value"])
        elif r["source"] != "fresh":
            real[f"{r['mesh']}_{r['level']}"] = r["value"]
    levels = [np.mean([np.mean(v) for (_, lv), v in per.items() if lv == level]) for level in LEVELS]
    paper = np.mean([np.mean(per[(m, "n2")]) for m in PAPER_N2])
    return [*levels, paper, *(real[pair] for pair in REAL)]


def expected_quality() -> dict[str, list[float | None]]:
    names = {r["mesh"] for r in _rows("quality.json") if r.get("source") == "fresh"}
    return {
        "noisy input": model_columns("quality.json", "angular_error_noisy"),
        "Laplacian smoothing, tuned": baseline_columns("laplacian", names),
        "Taubin smoothing, tuned": baseline_columns("taubin", names),
        "HC Laplacian, tuned": baseline_columns("hc", names),
        "bilateral normal filtering, tuned": baseline_columns("bilateral", names),
        "the paper (its own numbers)": [None, None, None, float(np.mean(list(PAPER_N2.values()))), None, None],
        "jaxdenoise, the paper's pipeline (15 iterations, no refinement)": model_columns("quality_without_refinement.json"),
        "jaxdenoise, `denoise`'s defaults": model_columns("quality.json"),
    }


def expected_speed() -> dict[str, list[float]]:
    values = {}
    for r in _rows("core.json"):
        if r.get("patch_faces", 120_000) == 120_000:  # denoise's default patch size
            values.setdefault((r["metric"], r["mesh"]), r["value"])
    metrics = {
        "preprocessing: graph, Graclus hierarchy, features, padding": "preprocessing",
        "network forward pass": "forward",
        "vertex update, 60 iterations": "vertex_update",
        "whole `denoise`, warm": "denoise_warm",
        "whole `denoise` in a new process, compilation cache off": "denoise_cold_process",
        "peak memory of that process": "denoise_peak_rss",
    }
    return {label: [values[(metric, mesh)] for mesh in ("sharp_sphere", "carter100K", "iron")]
            for label, metric in metrics.items()}


@pytest.mark.parametrize("header, expected", [(QUALITY_HEADER, expected_quality), (SPEED_HEADER, expected_speed)],
                         ids=["quality", "speed"])
def test_readme_tables_match_the_result_files(header, expected):
    shown, truth = table(header), expected()
    assert set(shown) == set(truth), f"rows differ: {sorted(set(shown) ^ set(truth))}"
    for label, values in truth.items():
        for column, (cell, value) in enumerate(zip(shown[label], values)):
            if value is None:
                assert cell is None, f"{label!r} column {column + 1}: {cell}, expected an empty cell"
            else:
                assert cell == pytest.approx(value, abs=0.0051), f"{label!r} column {column + 1}: {cell} vs {value:.4f}"


def test_a_changed_cell_is_caught(monkeypatch):
    # The check can fail: change one quoted number and it must.
    import sys

    shown = table(QUALITY_HEADER)["jaxdenoise, `denoise`'s defaults"]
    changed = README.replace(f"**{shown[0]:.2f}**", f"**{shown[0] + 0.1:.2f}**")
    assert changed != README
    monkeypatch.setattr(sys.modules[__name__], "README", changed)
    with pytest.raises(AssertionError):
        test_readme_tables_match_the_result_files(QUALITY_HEADER, expected_quality)
