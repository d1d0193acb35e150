"""Two models routed by the input's noise reading, on the held-back training meshes.

    python -m benchmarks.bench_routing --levels NAME --low MODEL[xK] --high MODEL[xK]
        [--thresholds T,T,...] [--name NAME]

A research measurement, not in the product. The noise channel's reading
(:func:`jaxdenoise.noise_level.noise_channel`: about 0.45 / 0.85 / 1.2 at the paper's n1 / n2 /
n3, near 0 on a clean mesh) picks one model per mesh: ``--low`` where the reading is below the
threshold, ``--high`` elsewhere. Each routed draw is then exactly one model's output on it, so its
error is that model's row in a ``bench_validation_levels`` file (``--levels NAME``, which must
hold both models at those passes and one network with the noise channel, whose rows carry each
draw's reading); nothing is run again for the draws. ``MODEL`` is a model's label in that file
(its path from the checkout), ``xK`` its passes (default 1). The clean CAD training meshes are
routed by their own reading, and the routed model's crease error on them is measured here
(:func:`experiments.evaluation.crease_errors`; two passes through a first stage of the model
itself).

Rows, per threshold: the routed mean per level (``validation_raw_deg``), how many draws went to
``--low`` (``routed_low``), and the clean CAD crease error near and away from creases. Writes
``benchmarks/results/routing.json`` (``NAME.json`` with ``--name``).
"""

from __future__ import annotations

import argparse
import json
import math
import re
from collections import defaultdict
from pathlib import Path

import numpy as np

from benchmarks.common import REPO, RESULTS, meshes_or_say_why, result_name, write_results
from benchmarks.quality_bars import model_and_about
from experiments import evaluation
from experiments.configs import get_config
from jaxdenoise import noise_level, pipeline, training

METRIC = "validation_raw_deg"


def model_and_passes(text: str) -> tuple[str, int]:
    """``("label", K)`` from ``label`` or ``labelxK`` (K 1 or 2: two passes are what the crease
    measurement can chain)."""
    found = re.fullmatch(r"(.+?)x(\d+)", text)
    label, passes = (found[1], int(found[2])) if found else (text, 1)
    if passes not in (1, 2):
        raise argparse.ArgumentTypeError(f"{text!r}: one or two passes, not {passes}")
    return label, passes


def thresholds(text: str) -> list[float]:
    """Comma-separated non-negative readings."""
    try:
        values = [float(t) for t in text.split(",") if t.strip()]
    except ValueError:
        values = []
    if not values or any(not (v >= 0 and math.isfinite(v)) for v in values):
        raise argparse.ArgumentTypeError(f"expected comma-separated readings >= 0, got {text!r}")
    return values


def draws_of(rows: list[dict], low: tuple[str, int], high: tuple[str, int]) -> dict[tuple, tuple]:
    """``{(mesh, level): (low value, high value, reading)}`` over the draws of a levels file's
    ``rows``; a draw missing either model or a reading raises ValueError naming it."""
    values = {(r["model"], r["passes"], r["mesh"], r["level"]): r["value"]
              for r in rows if r["metric"] == METRIC and r["mesh"] != "mean"}
    readings = {(r["mesh"], r["level"]): r["noise_reading"]
                for r in rows if r["metric"] == METRIC and "noise_reading" in r and r["mesh"] != "mean"}
    keys = sorted({(mesh, level) for (_, _, mesh, level) in values})
    out = {}
    for mesh, level in keys:
        pair = [values.get((*side, mesh, level)) for side in (low, high)]
        for side, value in zip((low, high), pair):
            if value is None:
                raise ValueError(f"no row of {side[0]} at {side[1]} pass(es) for {mesh} {level}; the file holds "
                                 f"{sorted({(m, p) for (m, p, _, _) in values})}")
        if (mesh, level) not in readings:
            raise ValueError(f"no noise reading for {mesh} {level}: the file holds no network with the noise channel")
        out[mesh, level] = (pair[0], pair[1], readings[mesh, level])
    return out


def route(draws: dict[tuple, tuple], threshold: float) -> dict[str, tuple[float, int, int]]:
    """``{level: (mean error, draws sent to low, draws)}`` with each draw taking the low model's
    value where its reading is below ``threshold`` and the high model's elsewhere."""
    per_level = defaultdict(list)
    for (_, level), (low, high, reading) in draws.items():
        per_level[level].append((low, True) if reading < threshold else (high, False))
    return {level: (float(np.mean([v for v, _ in picked])), sum(s for _, s in picked), len(picked))
            for level, picked in per_level.items()}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--levels", type=result_name, required=True, help="a bench_validation_levels results name")
    parser.add_argument("--low", type=model_and_passes, required=True, help="the model below the threshold")
    parser.add_argument("--high", type=model_and_passes, required=True, help="the model at or above it")
    parser.add_argument("--thresholds", type=thresholds, default=thresholds("0.6,0.8,1.0,1.2"))
    parser.add_argument("--name", type=result_name, default="routing")
    args = parser.parse_args(argv)
    draws = draws_of(json.loads((RESULTS / f"{args.levels}.json").read_text())["rows"], args.low, args.high)
    root = meshes_or_say_why()
    if root is None:
        return 0
    pipeline.enable_compilation_cache()
    config = get_config("bundled").replace(data=str(root / "synthetic"))
    cad = [m for m in training.load_cnr_meshes(config.data) if m.category == "cad"]
    readings = {m.name: noise_level.noise_channel(m.vertices, m.faces) for m in cad}
    creases = {}
    for side in (args.low, args.high):
        params, network, _ = model_and_about(None if side[0] == "bundled" else REPO / side[0])
        front = (params, network) if side[1] == 2 else None
        creases[side] = evaluation.crease_errors(params, network, cad, evaluation.CREASE_DEGREES, first_stage=front)
    rows = []
    for t in args.thresholds:
        for level, (mean, to_low, n) in sorted(route(draws, t).items()):
            rows += [{"metric": METRIC, "unit": "deg", "threshold": t, "mesh": "mean", "level": level, "meshes": n,
                      "value": mean},
                     {"metric": "routed_low", "unit": "draws", "threshold": t, "mesh": "all", "level": level,
                      "meshes": n, "value": to_low}]
        routed = {m.name: creases[args.low if readings[m.name] < t else args.high][m.name] for m in cad}
        for part in ("near", "away"):
            values = evaluation.crease_part_values(routed, part)
            rows.append({"metric": f"clean_cad_{part}_creases_deg", "unit": "deg", "threshold": t, "mesh": "mean",
                         "meshes": len(values), "value": float(np.mean(values))})
        print(f"threshold {t}:", " ".join(f"{r['level']} {r['value']:.3f}" for r in rows
                                          if r.get("threshold") == t and r["metric"] == METRIC),
              " ".join(f"{r['metric'].split('_')[2]} creases {r['value']:.2f}" for r in rows
                       if r.get("threshold") == t and r["metric"].startswith("clean_cad")), flush=True)
    path = write_results(args.name, rows, {"levels": args.levels, "low": list(args.low), "high": list(args.high),
                                           "clean_cad_readings": readings})
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
