"""The bundled model against the issue's quality bars, on the same test cases as the baselines.

    python -m benchmarks.bench_quality [--model PATH] [--first-stage PATH] [--adaptive-from NAME] [--draws 3]
        [--iterations N] [--frame-averaging none|signs] [--refinement adaptive|bilateral|none] [--name NAME]

``--model`` takes a model file or a training checkpoint (default: the weights bundled with the
package). Every ``synthetic/test`` original gets ``--draws`` fresh noise draws per level with the
seeds of ``bench_baselines`` (so the noisy meshes are the very ones the baselines were scored
on), plus the two real noisy test pairs. For each case: the network's raw normals and the mesh
after ``denoise``'s steps (one pass of the network, the vertex update, the refinement; each
option ``denoise``'s default unless given), by mean angular error and vertex-to-surface
distance, and the flat share of the mesh after the update, on which the adaptive refinement
decides. ``--refinement none`` is the paper's pipeline (``--name quality_without_refinement``).
With ``--first-stage``, a cascade (:mod:`jaxdenoise.training.cascade`): that model's network and
the vertex update run first, and ``--model`` runs on their output; the noise bound still measures
every displacement from the noisy input. ``--adaptive-from NAME``: a model other than the bundled
one, scored with the adaptive refinement that ``bench_refinement --model ... --name NAME`` chose
for it on the training meshes, as ``ADAPTIVE`` was chosen for the bundled model.
The bars and how they are met: :mod:`benchmarks.quality_bars`.

Writes ``benchmarks/results/NAME.json`` (every case, then one ``bar_*`` row per bar with
``met``) and ``NAME.md`` (default NAME: quality).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

from benchmarks.common import RESULTS, meshes_or_say_why, result_name, subset, write_results
from benchmarks.quality_bars import LEVELS, after_first_stage, bars, model_and_about, test_seed, tuned_params
from experiments.evaluation import bars_table
from jaxdenoise import baselines, mesh, metrics, noise_level, pipeline, refinement, routing, vertex_update
from jaxdenoise.datasets import CNRDataset


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", type=Path, help="a model file or checkpoint (default: the bundled model)")
    parser.add_argument("--first-stage", type=Path,
                        help="a cascade's first stage (a model file or checkpoint): its network and the vertex "
                             "update run first, and --model is the second stage on their output")
    parser.add_argument("--adaptive-from", type=result_name, metavar="NAME",
                        help="the adaptive refinement's threshold and settings as bench_refinement chose them for "
                             "this model (benchmarks/results/NAME.json) instead of jaxdenoise.refinement.ADAPTIVE")
    parser.add_argument("--draws", type=int, default=3)
    parser.add_argument("--test-meshes", help="comma-separated subset of synthetic/test")
    parser.add_argument("--iterations", type=int, default=pipeline.DenoiseOptions().iterations,
                        help="vertex-update iterations (default: %(default)s, denoise's default)")
    parser.add_argument("--frame-averaging", choices=pipeline.FRAME_AVERAGING,
                        default=pipeline.DenoiseOptions().frame_averaging,
                        help="DenoiseOptions.frame_averaging (default: %(default)s, denoise's default)")
    parser.add_argument("--refinement", choices=refinement.REFINEMENTS, default=pipeline.DenoiseOptions().refinement,
                        help="DenoiseOptions.refinement after the vertex update (default: %(default)s, denoise's "
                             "default; none: the paper's pipeline)")
    parser.add_argument("--name", type=result_name, default="quality",
                        help="results in benchmarks/results/NAME.json and NAME.md (a candidate model: not 'quality')")
    args = parser.parse_args(argv)
    root = meshes_or_say_why()
    if root is None:
        return 0
    if args.iterations < 0:
        parser.error(f"--iterations must be >= 0, got {args.iterations}")
    options = pipeline.DenoiseOptions(iterations=args.iterations, frame_averaging=args.frame_averaging,
                                      refinement=args.refinement)
    # The bundled default routes each case by its noise reading (jaxdenoise.routing), as denoise does.
    routed = args.model is None and args.first_stage is None
    if routed and args.adaptive_from is not None:
        parser.error("--adaptive-from goes with --model: the bundled default's routes have their own refinements")
    params, config, about = model_and_about(args.model)
    if routed:
        about = {"model": "the bundled default, routed by the noise reading (jaxdenoise.routing)",
                 "sha256": routing.hashes(), "routes": routing.described()}
    described = about["model"]
    if config.multi_scale:
        parser.error(f"{described}: a multi-scale network; this benchmark scores the single-scale update of "
                     "denoise's default (experiments.unregistered scores multi-scale ones)")
    adaptive = refinement.ADAPTIVE if args.adaptive_from is None else chosen_adaptive(args.adaptive_from)
    first = None
    if args.first_stage is not None:
        first_params, first_config, first_about = model_and_about(args.first_stage)
        first = (first_params, first_config)
        described = f"{first_about['model']}, then {described}"
    pipeline.enable_compilation_cache()
    test = CNRDataset(root / "synthetic", "test")
    try:
        names = subset(args.test_meshes, test.originals, "--test-meshes")
    except ValueError as error:
        parser.error(str(error))
    bilateral = baselines.get("bilateral")
    bilateral_params = tuned_params("bilateral")
    rows = []

    def run(name, noisy, original, index, diagonal, level, draw, source):
        # What denoise does, with the raw normals kept for scoring: one network pass, not two.
        start = time.perf_counter()
        prepared = mesh.prepare(noisy)
        # The input's noise estimate, measured once where denoise needs it (the route, the bound)
        # and reused for the first network that sees the input and for the reading row.
        needed = routed or options.noise_bound is not None
        sigma = noise_level.noise_sigma(prepared.vertices, prepared.faces) if needed else None
        if routed:  # the route's networks in turn, each on what the one before and the update left
            route = routing.route_of(prepared.vertices, prepared.faces, sigma)
            *front, (last_params, last_config) = routing.stages(route)
            route_adaptive = route.adaptive
        else:  # a cascade: the second network sees what the first and the update made
            front, last_params, last_config, route_adaptive = ([] if first is None else [first]), params, config, adaptive
        seen = prepared
        for stage in front:
            seen = after_first_stage(seen, stage, options)
        raw = pipeline.predict_normals(seen, last_params, last_config, options, sigma=None if front else sigma)
        vertices = vertex_update.update_vertices(seen.vertices, prepared.faces, raw, iterations=options.iterations)
        update_seconds = time.perf_counter() - start
        # What the adaptive refinement decides on (recorded for every refinement, outside the timing).
        flat = refinement.flat_share(vertices, prepared.faces)
        start_refinement = time.perf_counter()
        vertices = refinement.run(options.refinement, vertices, prepared.faces, adaptive=route_adaptive)
        if options.noise_bound is not None:  # as denoise does: do no harm
            vertices = noise_level.bound_displacement(prepared.vertices, prepared.faces, vertices, options.noise_bound,
                                                      sigma=sigma)
        result = prepared.to_trimesh(vertices, np.asarray(noisy.faces))
        seconds = update_seconds + time.perf_counter() - start_refinement
        truth = mesh.face_normals_and_areas(np.asarray(original.vertices), np.asarray(original.faces))[0]
        # Where the errors lie: the share of faces off by more than 10 degrees, ours and bilateral's.
        ours = metrics.angular_errors(result, original)
        classic = metrics.angular_errors(bilateral(noisy, **bilateral_params[level]), original)
        common = {"mesh": name, "faces": len(original.faces), "level": level, "draw": draw, "source": source,
                  **({"route": route.name} if routed else {})}
        values = {
            "angular_error_noisy": (metrics.mean_angular_error(noisy, original), "deg"),
            "angular_error_raw_normals": (float(metrics.angular_errors_of_normals(raw, truth).mean()), "deg"),
            "angular_error": (metrics.mean_angular_error(result, original), "deg"),
            "vertex_distance": (float(index.query(np.asarray(result.vertices))[0].mean() / diagonal), "bbox_diagonal"),
            "seconds": (seconds, "s"),
            "median_angular_error": (float(np.median(ours)), "deg"),
            "faces_above_10deg": (float(np.mean(ours > 10.0)), "fraction"),
            "bilateral_median_angular_error": (float(np.median(classic)), "deg"),
            "bilateral_faces_above_10deg": (float(np.mean(classic > 10.0)), "fraction"),
            "flat_share_after_update": (flat, "fraction"),
            # What a noise-channel network reads on this input (bench_routing routes by it).
            "noise_reading": (noise_level.noise_channel(prepared.vertices, prepared.faces, sigma), "n2_noise"),
        }
        rows.extend({"metric": k, "value": v, "unit": u, **common} for k, (v, u) in values.items())
        print(f"{name:12s} {level} {draw} noisy {values['angular_error_noisy'][0]:6.2f}  raw "
              f"{values['angular_error_raw_normals'][0]:6.2f}  after VU {values['angular_error'][0]:6.2f} deg"
              f"  ({seconds:.1f} s)", flush=True)

    for name in names:
        original = test.load_original(name)
        index, diagonal = metrics.SurfaceIndex(original), metrics.bounding_box_diagonal(original)
        for level in LEVELS:
            for pair in test.fresh_pairs(level, seed=test_seed(level), draws=args.draws, names=[name]):
                run(name, pair.noisy, original, index, diagonal, level, pair.draw, "fresh")
    for pair in test:
        index, diagonal = metrics.SurfaceIndex(pair.original), metrics.bounding_box_diagonal(pair.original)
        run(pair.name, pair.noisy, pair.original, index, diagonal, pair.level, "file", "real")

    rows += bars(rows, names)
    if first is not None:
        about = {**about, "first_stage": first_about}
    extra = {**about, "network": config.to_dict(), "draws": args.draws, "iterations": options.iterations,
             "frame_averaging": options.frame_averaging, "refinement": options.refinement,
             "noise_bound": options.noise_bound, "adaptive": adaptive, "adaptive_from": args.adaptive_from}
    path = write_results(args.name, rows, extra)
    (RESULTS / f"{args.name}.md").write_text(markdown(
        rows, f"{described}; {options.iterations} vertex-update iterations, frame averaging {options.frame_averaging}"
        f", refinement {options.refinement}"
        + ("" if args.adaptive_from is None else f" as bench_refinement chose it for this model ({args.adaptive_from})")))
    print(f"wrote {path} and {RESULTS / (args.name + '.md')}")
    return 0


def chosen_adaptive(name: str) -> dict:
    """The adaptive refinement that ``bench_refinement --name NAME`` chose (its threshold and its
    flat and general settings), from ``benchmarks/results/NAME.json``."""
    path = RESULTS / f"{name}.json"
    if not path.is_file():
        raise SystemExit(f"--adaptive-from {name}: no {path}; run python -m benchmarks.bench_refinement --name {name}")
    row = next((r for r in json.loads(path.read_text())["rows"] if r["metric"] == "adaptive_angular_error_mean"), None)
    if row is None:
        raise SystemExit(f"--adaptive-from {name}: {path} has no adaptive_angular_error_mean row")
    return {"threshold": row["threshold"], "flat": row["flat"], "general": row["general"]}


def markdown(rows: list[dict], described: str) -> str:
    table = defaultdict(list)
    for r in rows:
        if not r["metric"].startswith("bar_"):
            table[(r["source"], r["mesh"], r["level"], r["metric"])].append(r["value"])
    keys = sorted({k[:3] for k in table}, key=lambda k: (k[0] != "fresh", k[2], k[1]))
    lines = ["# The model on the test set", "", f"Model: {described}. Generated by "
             "benchmarks/bench_quality.py; the fresh noise is the one `bench_baselines` scored.", "",
             "## Bars", ""] + bars_table(rows)
    lines += ["", "## Per mesh (mean over draws)", "",
              "Median and share of faces above 10 degrees: ours / bilateral (at its tuned parameters) on the "
              "same noisy mesh.", "",
              "Flat share: of the mesh after the first vertex update (`jaxdenoise.refinement.flat_share`); "
              f"the adaptive refinement uses its flat setting above {refinement.ADAPTIVE['threshold']}.", "",
              "| source | mesh | level | noisy | raw normals | after vertex update | vertex distance (1e-3) "
              "| median | faces > 10 deg | flat share |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for key in keys:
        m = lambda metric: np.mean(table[(*key, metric)])  # noqa: E731
        lines.append(f"| {key[0]} | {key[1]} | {key[2]} | {m('angular_error_noisy'):.2f} | "
                     f"{m('angular_error_raw_normals'):.2f} | {m('angular_error'):.2f} | "
                     f"{1e3 * m('vertex_distance'):.3f} | {m('median_angular_error'):.2f} / "
                     f"{m('bilateral_median_angular_error'):.2f} | {100 * m('faces_above_10deg'):.1f}% / "
                     f"{100 * m('bilateral_faces_above_10deg'):.1f}% | {m('flat_share_after_update'):.2f} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
