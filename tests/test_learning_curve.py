"""The learning-curve benchmark lays stages end to end on one step axis."""

import json

from benchmarks.bench_learning_curve import stage_rows, svg_lines


def test_stages_are_laid_end_to_end_and_losses_averaged_per_window(tmp_path):
    first = [{"step": k, "loss": float(k)} for k in range(1, 5)]
    first[-1]["validation"] = 9.0
    second = [{"step": k, "loss": 10.0} for k in range(1, 3)]
    second[-1]["validation"] = 8.0
    (tmp_path / "a.json").write_text(json.dumps({"history": first}))
    (tmp_path / "b.json").write_text(json.dumps(second))  # a bare list of entries works too
    stages = [{"config": "a", "history": str(tmp_path / "a.json")}, {"config": "b", "history": str(tmp_path / "b.json")}]
    rows = stage_rows(stages, window=2)
    validation = [(r["step"], r["value"], r["stage"]) for r in rows if r["metric"] == "validation"]
    assert validation == [(4, 9.0, "a"), (6, 8.0, "b")]
    losses = [(r["step"], r["value"]) for r in rows if r["metric"] == "train_loss_mean_2"]
    assert losses == [(2, 1.5), (4, 3.5), (6, 10.0)]
    assert svg_lines(rows, 2).startswith("<svg")
