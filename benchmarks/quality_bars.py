"""What the benchmarks that score a model share about the issue's quality bars: the noise levels
and seeds of the test cases, the bars themselves (from the tuned baselines of ``baselines.json``
and the paper's own numbers), and how a model is loaded and named in a results row.

The bars (:func:`bars`):

- per level, the fresh-noise mean after vertex updating at most :data:`RATIO` x the best tuned
  baseline's;
- at n2, the mean over the meshes of :data:`PAPER_N2` at most the mean of the paper's own
  numbers on them (reference.md, "Numbers to beat");
- on each real noisy pair, below every baseline.
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

import numpy as np

from benchmarks.common import RESULTS
from jaxdenoise import mesh, pipeline, unet, weights
from jaxdenoise.training import load_network

LEVELS = ("n1", "n2", "n3")
RATIO = 0.85
# Paper, CNR synthetic test set, intermediate noise (reference.md, "Numbers to beat").
PAPER_N2 = {"joint": 1.81, "part_Lp": 2.33, "screwdriver": 3.15, "nicolo": 4.09, "carter100K": 5.63}
# The fresh noise of the test cases: seed TEST_SEED + the level's index, for the baselines and
# every model scored against them, so that all are scored on the very same noisy meshes.
TEST_SEED = 2000


def test_seed(level: str) -> int:
    """The seed of the fresh test noise at ``level`` (``CNRDataset.fresh_pairs``)."""
    return TEST_SEED + LEVELS.index(level)


def model_and_about(path: Path | None) -> tuple[dict, unet.UNetConfig, dict]:
    """``(params, config, about)`` of a model file, a training checkpoint, or the bundled model
    (``path`` None), ``about`` holding the fields that name the model in a results row: its
    description and the SHA-256 of its file."""
    if path is None and weights.bundled_bytes() is None:
        raise SystemExit("no bundled model in this checkout: pass --model PATH")
    params, config, described = load_network(path)
    return params, config, {"model": described, "sha256": weights.sha256(path)}


def after_first_stage(prepared: mesh.PreparedMesh, first, options: pipeline.DenoiseOptions) -> mesh.PreparedMesh:
    """``prepared`` with its vertices where a cascade's first stage (``(params, config)``: its
    network, then ``options.iterations`` of the vertex update) leaves them: what the second
    network sees. The faces, the order and the frame are ``prepared``'s."""
    return pipeline.network_stage(prepared, *first, options)


def baselines_results() -> dict:
    """The committed ``baselines.json`` (``python -m benchmarks.bench_baselines``)."""
    return json.loads((RESULTS / "baselines.json").read_text())


def tuned_params(baseline: str = "bilateral") -> dict[str, dict]:
    """``{level: parameters}`` of a baseline as tuned on the training meshes (``baselines.json``)."""
    return {t["level"]: t["params"] for t in baselines_results()["tuning"]["results"] if t["baseline"] == baseline}


def baseline_means(names: list[str]) -> tuple[dict, dict]:
    """``({level: (name, fresh mean over the meshes ``names``)} of the best baseline,
    {(mesh, baseline): real value})``. Means are over meshes of per-mesh means over draws, as
    for the model."""
    fresh = defaultdict(list)
    real = {}
    for r in baselines_results()["rows"]:
        if r["metric"] != "angular_error" or r["baseline"] == "noisy":
            continue
        if r["source"] == "fresh" and r["mesh"] in names:
            fresh[(r["level"], r["baseline"], r["mesh"])].append(r["value"])
        else:
            real[(r["mesh"], r["baseline"])] = r["value"]
    best = {}
    for level in LEVELS:
        per_mesh = defaultdict(list)
        counts = defaultdict(int)
        for (lv, b, _), values in fresh.items():
            if lv == level:
                per_mesh[b].append(np.mean(values))
                counts[b] += len(values)
        # sd_filter is scored on one draw only: compare only baselines scored on every draw.
        full = max(counts.values())
        means = {b: float(np.mean(v)) for b, v in per_mesh.items() if counts[b] == full and len(v) == len(names)}
        name = min(means, key=means.get)
        best[level] = (name, means[name])
    return best, real


def bars(rows: list[dict], names: list[str]) -> list[dict]:
    """One row per bar of the issue, with the model's value, the bar and whether it is met.
    ``rows``: ``angular_error`` rows with ``source`` (fresh or real), ``mesh`` and ``level``;
    ``names``: the test meshes scored on fresh noise."""
    best, real = baseline_means(names)
    error = defaultdict(list)
    for r in rows:
        if r["metric"] == "angular_error":
            error[(r["source"], r["mesh"], r["level"])].append(r["value"])
    out = []
    for level in LEVELS:
        per_mesh = [np.mean(v) for (s, m, lv), v in error.items() if s == "fresh" and lv == level]
        if not per_mesh:
            continue
        value, (name, baseline) = float(np.mean(per_mesh)), best[level]
        out.append({"metric": "bar_fresh_vs_best_baseline", "value": value, "unit": "deg", "mesh": "all",
                    "faces": None, "level": level, "bar": RATIO * baseline, "best_baseline": name,
                    "best_baseline_value": baseline, "ratio": value / baseline, "met": value <= RATIO * baseline})
    paper = [m for m in PAPER_N2 if ("fresh", m, "n2") in error]
    if len(paper) == len(PAPER_N2):
        value = float(np.mean([np.mean(error[("fresh", m, "n2")]) for m in paper]))
        bar = float(np.mean(list(PAPER_N2.values())))
        out.append({"metric": "bar_paper_n2_meshes", "value": value, "unit": "deg", "mesh": ",".join(paper),
                    "faces": None, "level": "n2", "bar": bar, "met": value <= bar,
                    "per_mesh": {m: float(np.mean(error[("fresh", m, "n2")])) for m in paper}, "paper": PAPER_N2})
    for (source, mesh_name, level), values in error.items():
        if source != "real":
            continue
        others = {b: v for (m, b), v in real.items() if m == mesh_name}
        name = min(others, key=others.get)
        out.append({"metric": "bar_real_pair_vs_every_baseline", "value": values[0], "unit": "deg",
                    "mesh": mesh_name, "faces": None, "level": level, "bar": others[name], "best_baseline": name,
                    "met": values[0] < others[name]})
    return out
