"""bench_baselines --keep-others: a rerun of some baselines keeps the others' committed rows."""

from benchmarks.bench_baselines import keep_others


def _row(baseline, value):
    return {"metric": "angular_error", "value": value, "unit": "deg", "mesh": "joint", "faces": 10, "level": "n1",
            "baseline": baseline, "draw": 0, "source": "fresh"}


def test_keep_others_keeps_only_the_baselines_not_rerun():
    committed = {"date": "2026-12-14", "command": "python -m benchmarks.bench_baselines", "machine": {"cpu": "x"},
                 "rows": [_row("noisy", 12.0), _row("hc", 9.0), _row("sd_filter", 7.0), _row("bilateral", 3.0)],
                 "tuning": {"results": [{"baseline": "hc", "level": "n1"}, {"baseline": "sd_filter", "level": "n1"},
                                        {"baseline": "bilateral", "level": "n1"}],
                            "grids": {"hc": {"alpha": [0.1]}, "sd_filter": {"lam": [1.0]}, "bilateral": {}}}}
    rows, tuning, grids = [_row("noisy", 12.0), _row("hc", 5.0)], [{"baseline": "hc", "level": "n1"}], {"hc": {}}
    kept = keep_others(committed, {"hc"}, rows, tuning, grids)
    assert kept["baselines"] == ["bilateral", "sd_filter"] and kept["date"] == "2026-12-14"
    # the rerun's hc row and the noisy input are this run's, once each; the others come from the file
    assert sorted((r["baseline"], r["value"]) for r in rows) == [("bilateral", 3.0), ("hc", 5.0), ("noisy", 12.0),
                                                                 ("sd_filter", 7.0)]
    assert [t["baseline"] for t in tuning] == ["hc", "sd_filter", "bilateral"]
    assert grids == {"hc": {}, "sd_filter": {"lam": [1.0]}, "bilateral": {}}
