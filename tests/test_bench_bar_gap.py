"""bench_bar_gap: each mesh's share of a bar's gap, and that the shares add up to the bar's own gap."""

import json

import pytest

from benchmarks import bench_bar_gap
from benchmarks.common import RESULTS
from benchmarks.quality_bars import baseline_means, baselines_results, bars


def _rows_by(rows, metric):
    return {r["mesh"]: r for r in rows if r["metric"] == metric}


def test_shares_of_a_hand_worked_case():
    model = {("n1", "a"): 2.0, ("n1", "b"): 4.0}
    baselines = {("n1", "bilateral", "a"): 2.0, ("n1", "bilateral", "b"): 2.0,
                 ("n1", "taubin", "a"): 1.0, ("n1", "taubin", "b"): 3.0,
                 ("n1", "noisy", "a"): 0.5, ("n1", "noisy", "b"): 0.5}
    rows = bench_bar_gap.gap_rows(model, baselines, {"n1": "bilateral"})
    shares = _rows_by(rows, "gap_share_deg")
    # (2 - 0.85 x 2) / 2 and (4 - 0.85 x 2) / 2; the gap is mean(2, 4) - 0.85 x mean(2, 2).
    assert shares["a"]["value"] == pytest.approx(0.15)
    assert shares["b"]["value"] == pytest.approx(1.15)
    assert _rows_by(rows, "gap_deg")["all"]["value"] == pytest.approx(3.0 - 1.7)
    assert shares["a"]["ratio_to_baseline"] == pytest.approx(1.0)
    assert shares["b"]["ratio_to_baseline"] == pytest.approx(2.0)
    # The best on each mesh is a baseline's, never the noisy input's.
    assert (shares["a"]["best_on_mesh"], shares["a"]["best_on_mesh_deg"]) == ("taubin", 1.0)
    assert (shares["b"]["best_on_mesh"], shares["b"]["best_on_mesh_deg"]) == ("bilateral", 2.0)


def test_a_mesh_the_baseline_was_not_scored_on_is_named():
    model = {("n2", "a"): 2.0, ("n2", "ghost"): 3.0}
    baselines = {("n2", "bilateral", "a"): 2.0}
    with pytest.raises(ValueError, match="ghost"):
        bench_bar_gap.gap_rows(model, baselines, {"n2": "bilateral"})


@pytest.mark.parametrize("name", ["quality", "quality_without_refinement"])
def test_the_gap_is_the_committed_bars_value_minus_its_bar(name):
    path = RESULTS / f"{name}.json"
    if not path.is_file():
        pytest.skip(f"no committed {path.name}")
    quality_rows = json.loads(path.read_text())["rows"]
    model = bench_bar_gap.mesh_means(quality_rows)
    names = sorted({m for _, m in model})
    best = {level: chosen for level, (chosen, _) in baseline_means(names)[0].items()}
    rows = bench_bar_gap.gap_rows(model, bench_bar_gap.mesh_means(baselines_results()["rows"], key="baseline"), best)
    expected = {r["level"]: r["value"] - r["bar"] for r in bars(quality_rows, names)
                if r["metric"] == "bar_fresh_vs_best_baseline"}
    got = {r["level"]: r["value"] for r in rows if r["metric"] == "gap_deg"}
    assert got == pytest.approx(expected, abs=1e-9)
    for level in got:
        assert sum(r["value"] for r in rows if r["metric"] == "gap_share_deg" and r["level"] == level) \
            == pytest.approx(got[level], abs=1e-12)


def test_a_results_name_with_a_folder_is_refused(capsys):
    with pytest.raises(SystemExit) as stop:
        bench_bar_gap.main(["--quality", "../quality"])
    assert stop.value.code == 2
    assert "is not a results name" in capsys.readouterr().err


def test_a_quality_file_on_meshes_the_baselines_never_scored_is_refused_by_name(tmp_path, monkeypatch):
    rows = [{"metric": "angular_error", "value": 3.0, "unit": "deg", "mesh": "ghost", "level": "n1",
             "draw": 0, "source": "fresh"}]
    (tmp_path / "other.json").write_text(json.dumps({"rows": rows}))
    monkeypatch.setattr(bench_bar_gap, "RESULTS", tmp_path)
    with pytest.raises(SystemExit, match="no fresh noise on ghost"):
        bench_bar_gap.main(["--quality", "other"])
    (tmp_path / "empty.json").write_text(json.dumps({"rows": []}))
    with pytest.raises(SystemExit, match="no fresh-noise angular_error rows"):
        bench_bar_gap.main(["--quality", "empty"])
    assert not (tmp_path / "bar_gap.json").exists()
