"""Noise beyond the paper's levels: a model against bilateral filtering at 0.5 mean edge lengths.

    python -m benchmarks.bench_strong_noise [--model PATH] [--first-stage PATH] [--adaptive-from NAME]
        [--strength 0.5] [--draws 3] [--test-meshes a,b]

Users' scans are not capped at the paper's n3 (0.3 mean edge lengths). Issue 26 asks for a model
below tuned bilateral filtering at 0.5 on fresh draws on the test meshes. As in
``bench_baselines``: bilateral filtering is tuned at that strength on the training meshes it is
tuned on at n1-n3 (one draw each, seed 1000, ``jaxdenoise.baselines.tune``); then every
``synthetic/test`` original gets ``--draws`` fresh draws (seed :data:`STRONG_SEED`), on which the
noisy mesh, the tuned filter and ``jaxdenoise.denoise`` with the model are scored, ``denoise``
both with its defaults and with ``refinement="none"`` (the paper's pipeline), so a gain of the
network is told apart from a gain of the refinement.

With ``--first-stage``, a cascade, as ``bench_quality --first-stage`` scores it (research, not in
``denoise``): that model's network and the vertex update, then ``--model``'s network, the update,
the refinement (``--adaptive-from NAME``: the adaptive rule ``bench_refinement`` chose for the
cascade) and the noise bound measured on the noisy input, as ``denoise`` does.

Writes ``benchmarks/results/NAME.json`` (default NAME: strong_noise): one ``angular_error`` and
``vertex_distance`` row per method and case, one ``noise_reading`` row per case (what
:func:`jaxdenoise.noise_level.noise_channel` reads on the noisy input, by which a router would
send it), then ``bar_strong_noise_vs_bilateral`` rows (the
mean over meshes of per-mesh means; one for each pipeline, with ``met``) and per-mesh
``mean_angular_error`` rows.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

from benchmarks.bench_baselines import DEFAULT_TUNE
from benchmarks.bench_quality import chosen_adaptive
from benchmarks.common import meshes_or_say_why, result_name, subset, write_results
from benchmarks.quality_bars import after_first_stage, model_and_about
from jaxdenoise import baselines, mesh, noise_level, pipeline, refinement, routing
from jaxdenoise.datasets import CNRDataset
from jaxdenoise.metrics import SurfaceIndex, bounding_box_diagonal, mean_angular_error

STRENGTH = 0.5
# The seeds of the fresh noise: tuning as bench_baselines tunes, testing apart from n1-n3's 2000-2002.
TUNE_SEED = 1000
STRONG_SEED = 2010
# The pipelines scored: denoise's defaults, and the paper's (no refinement).
PIPELINES = {"denoise": pipeline.DenoiseOptions(), "denoise_without_refinement": pipeline.DenoiseOptions(refinement="none")}


def bar_rows(rows: list[dict], strength: float) -> list[dict]:
    """Per-mesh means over draws of each method, and one bar row per pipeline: its mean over the
    meshes against tuned bilateral filtering's on the same cases (met when strictly below)."""
    per_case = defaultdict(list)
    for r in rows:
        if r["metric"] == "angular_error":
            per_case[(r["method"], r["mesh"])].append(r["value"])
    methods = sorted({m for m, _ in per_case})
    meshes = sorted({n for _, n in per_case})
    means = {key: float(np.mean(v)) for key, v in per_case.items()}
    out = [{"metric": "mean_angular_error", "value": means[(m, n)], "unit": "deg", "mesh": n, "faces": None,
            "level": strength, "method": m, "draws": len(per_case[(m, n)])}
           for m in methods for n in meshes if (m, n) in means]
    if "bilateral" not in methods:
        return out
    bilateral = float(np.mean([means[("bilateral", n)] for n in meshes]))
    for name in PIPELINES:
        if name not in methods:
            continue
        value = float(np.mean([means[(name, n)] for n in meshes]))
        below = [n for n in meshes if means[(name, n)] < means[("bilateral", n)]]
        out.append({"metric": "bar_strong_noise_vs_bilateral", "value": value, "unit": "deg", "mesh": "all",
                    "faces": None, "level": strength, "method": name, "bar": bilateral, "ratio": value / bilateral,
                    "met": value < bilateral, "meshes_below_bilateral": below, "meshes": meshes})
    return out


def cascade_denoise(noisy, first, params, config, options: pipeline.DenoiseOptions, adaptive: dict):
    """What ``denoise`` would return with a cascade in place of its one network: ``first``'s
    network and the update, then ``(params, config)``'s and the update, the refinement and the
    noise bound on the noisy input's own noise estimate."""
    prepared = mesh.prepare(noisy)
    vertices = pipeline.network_stage(after_first_stage(prepared, first, options), params, config, options).vertices
    vertices = refinement.run(options.refinement, vertices, prepared.faces, adaptive=adaptive)
    if options.noise_bound is not None:
        vertices = noise_level.bound_displacement(prepared.vertices, prepared.faces, vertices, options.noise_bound)
    return prepared.to_trimesh(vertices, np.asarray(noisy.faces))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", type=Path, help="a model file or checkpoint (default: the bundled model)")
    parser.add_argument("--first-stage", type=Path, help="a cascade's first stage (model file or checkpoint)")
    parser.add_argument("--adaptive-from", type=result_name, metavar="NAME",
                        help="with --first-stage: the adaptive refinement a bench_refinement file chose")
    parser.add_argument("--strength", type=float, default=STRENGTH, help="noise in mean edge lengths (default 0.5)")
    parser.add_argument("--draws", type=int, default=3, help="fresh draws per test mesh")
    parser.add_argument("--tune-meshes", default=DEFAULT_TUNE, help="synthetic/train meshes bilateral is tuned on")
    parser.add_argument("--test-meshes", help="comma-separated subset of synthetic/test")
    parser.add_argument("--name", type=result_name, default="strong_noise")
    args = parser.parse_args(argv)
    if not 0.0 < args.strength <= 2.0:
        parser.error(f"--strength must lie in (0, 2] mean edge lengths, got {args.strength}")
    if args.draws < 1:
        parser.error(f"--draws must be at least 1, got {args.draws}")
    root = meshes_or_say_why()
    if root is None:
        return 0
    train, test = CNRDataset(root / "synthetic", "train"), CNRDataset(root / "synthetic", "test")
    try:
        tune_names = subset(args.tune_meshes, train.originals, "--tune-meshes")
        names = subset(args.test_meshes, test.originals, "--test-meshes")
    except ValueError as error:
        parser.error(str(error))
    if args.adaptive_from and args.first_stage is None:
        parser.error("--adaptive-from goes with --first-stage")
    params, config, about = model_and_about(args.model)
    if args.model is None and args.first_stage is None:  # the bundled default: denoise routes each draw
        params, config = None, None
        about = {"model": "the bundled default, routed by the noise reading (jaxdenoise.routing)",
                 "sha256": routing.hashes(), "routes": routing.described()}
    first, adaptive = None, refinement.ADAPTIVE
    if args.first_stage is not None:
        first_params, first_config, first_about = model_and_about(args.first_stage)
        if config.multi_scale or first_config.multi_scale:
            parser.error("a cascade of multi-scale networks: this benchmark runs a cascade with the single-scale "
                         "update of denoise's default")
        first, about = (first_params, first_config), {**about, "first_stage": first_about}
        if args.adaptive_from:
            adaptive = chosen_adaptive(args.adaptive_from)
            about["adaptive_from"] = args.adaptive_from
    pipeline.enable_compilation_cache()
    bilateral = baselines.get("bilateral")
    pairs = [(p.noisy, p.original) for p in train.fresh_pairs(args.strength, seed=TUNE_SEED, names=tune_names)]
    start = time.perf_counter()
    tuned = baselines.tune(bilateral, pairs, args.strength)
    print(f"tuned bilateral at {args.strength}: {tuned.score:.2f} deg on {', '.join(tune_names)}  {tuned.params}"
          f"  edges {tuned.edges}  ({len(tuned.trials)} points, {time.perf_counter() - start:.0f} s)", flush=True)

    rows = []
    for name in names:
        original = test.load_original(name)
        index, diagonal = SurfaceIndex(original), bounding_box_diagonal(original)
        for pair in test.fresh_pairs(args.strength, seed=STRONG_SEED, draws=args.draws, names=[name]):
            results = {"noisy": pair.noisy, "bilateral": bilateral(pair.noisy, **tuned.params)}
            for method, options in PIPELINES.items():
                results[method] = (pipeline.denoise(pair.noisy, params, config, options) if first is None
                                   else cascade_denoise(pair.noisy, first, params, config, options, adaptive))
            common = {"mesh": name, "faces": len(original.faces), "level": args.strength, "draw": pair.draw}
            line = []
            for method, result in results.items():
                angular = mean_angular_error(result, original)
                distance = float(index.query(np.asarray(result.vertices))[0].mean() / diagonal)
                rows.append({"metric": "angular_error", "value": angular, "unit": "deg", "method": method, **common})
                rows.append({"metric": "vertex_distance", "value": distance, "unit": "bbox_diagonal", "method": method,
                             **common})
                line.append(f"{method} {angular:6.2f}")
            # What the noise channel reads on the input: a router by the reading sends this draw by it.
            prepared = mesh.prepare(pair.noisy)
            reading = noise_level.noise_channel(prepared.vertices, prepared.faces)
            rows.append({"metric": "noise_reading", "value": reading, "unit": "n2_noise", "method": "noisy", **common})
            print(f"{name:12s} {pair.draw}  " + "  ".join(line) + f"  reading {reading:.2f}", flush=True)
    rows += bar_rows(rows, args.strength)
    for r in rows:
        if r["metric"] == "bar_strong_noise_vs_bilateral":
            print(f"{r['method']}: {r['value']:.2f} deg against bilateral's {r['bar']:.2f} "
                  f"({'met' if r['met'] else 'not met'}; below it on {len(r['meshes_below_bilateral'])} of "
                  f"{len(r['meshes'])} meshes)")
    extra = {**about, "strength": args.strength, "draws": args.draws, "tune_seed": TUNE_SEED, "test_seed": STRONG_SEED,
             "tuning": {"baseline": "bilateral", "train_meshes": tune_names, "params": tuned.params,
                        "train_angular_error": tuned.score, "points_scored": len(tuned.trials), "edges": tuned.edges}}
    print(f"wrote {write_results(args.name, rows, extra)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
