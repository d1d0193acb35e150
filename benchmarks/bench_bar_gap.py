"""Where the bars at 0.85 x the best baseline are lost: each test mesh's share of the gap.

    python -m benchmarks.bench_bar_gap [--quality NAME ...] [--name NAME]

A level's bar (:func:`benchmarks.quality_bars.bars`) compares a model's fresh-noise error,
averaged over the test meshes, with 0.85 x the best tuned baseline's average. The gap (the mean
minus the bar) is therefore the mean over the meshes of (the model's error on the mesh - 0.85 x
the baseline's on it), so it splits exactly into one share per mesh. The meshes with the largest
shares are where the next gain has to come from; a negative share is a mesh already below its
part of the bar. Nothing runs a model: this reads committed results only (each ``bench_quality``
file and ``baselines.json``, scored on the very same noisy meshes).

Rows, per quality file, level and mesh: the model's mean over the draws (``model_deg``), the
level's best baseline's (``baseline_deg``, with the baseline's name), the best of every baseline
on that mesh (``best_on_mesh_deg``), the ratio to the level's baseline (``ratio_to_baseline``)
and the mesh's share of the gap (``gap_share_deg``); per file and level, the gap (``gap_deg``,
mesh ``all``). Writes ``benchmarks/results/bar_gap.json`` (``NAME.json`` with ``--name``).
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict

import numpy as np

from benchmarks.common import RESULTS, result_name, write_results
from benchmarks.quality_bars import LEVELS, RATIO, baseline_means, baselines_results


def mesh_means(rows: list[dict], key: str | None = None) -> dict[tuple, float]:
    """``{(level, [rows' key value,] mesh): mean over draws}`` of the fresh-noise ``angular_error``
    rows (``key``: ``"baseline"`` for ``baselines.json``, None for a model's file)."""
    values = defaultdict(list)
    for r in rows:
        if r["metric"] == "angular_error" and r.get("source") == "fresh":
            values[(r["level"],) + ((r[key],) if key else ()) + (r["mesh"],)].append(r["value"])
    return {k: float(np.mean(v)) for k, v in values.items()}


def gap_rows(model: dict[tuple, float], baselines: dict[tuple, float], best: dict[str, str],
             ratio: float = RATIO) -> list[dict]:
    """The rows of one model (``model``: ``{(level, mesh): error}``) against the baselines
    (``{(level, baseline, mesh): error}``), ``best`` naming each level's best baseline. Each
    level's shares sum to its gap, mean(model) - ratio x mean(best baseline), over the meshes the
    model was scored on at that level."""
    out = []
    for level in LEVELS:
        meshes = sorted(m for lv, m in model if lv == level)
        if not meshes:
            continue
        name = best[level]
        missing = [m for m in meshes if (level, name, m) not in baselines]
        if missing:
            raise ValueError(f"{name} has no {level} score on {', '.join(missing)}: the model's file and "
                             f"baselines.json must hold the same test meshes")
        shares = []
        for m in meshes:
            ours, theirs = model[(level, m)], baselines[(level, name, m)]
            on_mesh = {b: v for (lv, b, mm), v in baselines.items() if lv == level and mm == m and b != "noisy"}
            best_here = min(on_mesh, key=on_mesh.get)
            share = (ours - ratio * theirs) / len(meshes)
            shares.append(share)
            out.append({"metric": "gap_share_deg", "value": share, "unit": "deg", "mesh": m, "faces": None,
                        "level": level, "model_deg": ours, "baseline": name, "baseline_deg": theirs,
                        "ratio_to_baseline": ours / theirs, "best_on_mesh": best_here,
                        "best_on_mesh_deg": on_mesh[best_here]})
        out.append({"metric": "gap_deg", "value": float(np.sum(shares)), "unit": "deg", "mesh": "all",
                    "faces": None, "level": level, "meshes": len(meshes), "baseline": name})
    return out


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quality", nargs="+", type=result_name, default=["quality", "quality_without_refinement"],
                        help="bench_quality results names (default: the default's, with and without the refinement)")
    parser.add_argument("--name", type=result_name, default="bar_gap")
    args = parser.parse_args(argv)
    baselines = mesh_means(baselines_results()["rows"], key="baseline")
    rows = []
    for name in args.quality:
        path = RESULTS / f"{name}.json"
        if not path.is_file():
            raise SystemExit(f"no results file {path}: run python -m benchmarks.bench_quality --name {name} first")
        model = mesh_means(json.loads(path.read_text())["rows"])
        names = sorted({m for _, m in model})
        if not names:
            raise SystemExit(f"{path} has no fresh-noise angular_error rows: is it a bench_quality file?")
        unscored = sorted(set(names) - {m for _, _, m in baselines})
        if unscored:
            raise SystemExit(f"{name}: baselines.json scored no fresh noise on {', '.join(unscored)}; the bars "
                             f"compare the test meshes both files hold (python -m benchmarks.bench_baselines)")
        try:
            best = {level: chosen for level, (chosen, _) in baseline_means(names)[0].items()}
            found = gap_rows(model, baselines, best)
        except ValueError as error:  # a test mesh that baselines.json did not score
            raise SystemExit(f"{name}: {error}") from None
        rows += [{**r, "quality": name} for r in found]
        for gap in (r for r in found if r["metric"] == "gap_deg"):
            shares = sorted((r for r in found if r["level"] == gap["level"] and r["metric"] == "gap_share_deg"),
                            key=lambda r: -r["value"])
            print(f"{name:28s} {gap['level']}  gap {gap['value']:+.3f} deg over {gap['meshes']} meshes "
                  f"({RATIO} x {gap['baseline']})")
            print("    " + ", ".join(f"{r['mesh']} {r['value']:+.2f}" for r in shares))
    path = write_results(args.name, rows, {"quality": args.quality, "ratio": RATIO})
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
