"""The shipped model against the issue's quality bar, on the same test cases as the baselines.

    python -m benchmarks.bench_quality [--model PATH] [--draws 3] [--iterations N]
        [--frame-averaging none|signs|random] [--frame-rotations K] [--refinement adaptive|bilateral|none]

``--model`` takes a model file or a training checkpoint (default: the weights bundled with the
package). Every ``synthetic/test`` original gets ``--draws`` fresh noise draws per level with the
seeds of ``bench_baselines`` (so the noisy meshes are the very ones the baselines were scored
on), plus the two real noisy test pairs. For each case: the network's raw normals and the mesh
after the vertex update (``denoise``'s default options: one pass of the network, 15 iterations,
then the adaptive refinement; or ``--iterations N``, ``--frame-averaging``, ``--refinement
bilateral|none``, ``none`` being the paper's pipeline), by mean angular error (degrees) and
vertex-to-surface distance (bounding-box diagonals), and the flat share of the mesh after the
update, on which the adaptive refinement decides. The bars, from ``baselines.json``:

- per level, the fresh-noise mean after vertex updating at most 0.85 x the best tuned baseline's;
- at n2, the mean over joint, part_Lp, screwdriver, nicolo and carter100K at most the mean of
  the paper's own numbers on them (reference.md);
- on each real noisy pair, below every baseline.

Writes ``benchmarks/results/quality.json`` (every case, then one ``bar_*`` row per bar with
``met``) and ``benchmarks/results/quality.md``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

from benchmarks.common import RESULTS, meshes_or_say_why, result_name, write_results
from jaxdenoise import baselines, mesh, metrics, pipeline, refinement, train, unet, vertex_update, weights
from jaxdenoise.datasets import CNRDataset

LEVELS = ("n1", "n2", "n3")
RATIO = 0.85
# Paper, CNR synthetic test set, intermediate noise (reference.md, "Numbers to beat").
BUNDLED = Path(weights.__file__).parent / "weights" / weights.BUNDLED
PAPER_N2 = {"joint": 1.81, "part_Lp": 2.33, "screwdriver": 3.15, "nicolo": 4.09, "carter100K": 5.63}


def model_sha256(path: Path | None) -> str:
    """The SHA-256 of a model file or checkpoint, or of the bundled model (``path`` None)."""
    return hashlib.sha256((path or BUNDLED).read_bytes()).hexdigest()


def load_any(path: Path | None) -> tuple[dict, unet.UNetConfig, str]:
    """``(params, config, description)`` of a model file, a checkpoint, or the bundled model."""
    if path is None:
        bundled = weights.bundled_model()
        if bundled is None:
            raise SystemExit("no bundled model in this checkout: pass --model PATH")
        return (*bundled, "bundled jaxdenoise/weights/model.msgpack")
    from flax import serialization

    data = path.read_bytes()
    payload = serialization.msgpack_restore(data)
    if "opt_state" in payload:  # a training checkpoint
        run = train.saved_run(payload)
        return run.params, run.network, f"checkpoint {path} at step {run.step}"
    return (*weights.model_from_bytes(data, str(path)), f"model {path}")


def model_and_about(path: Path | None) -> tuple[dict, unet.UNetConfig, dict]:
    """``(params, config, about)``: :func:`load_any`, with the fields that name the model in a
    results row (its description and the SHA-256 of its file)."""
    params, config, described = load_any(path)
    return params, config, {"model": described, "sha256": model_sha256(path)}


def baseline_means(names: list[str]) -> tuple[dict, dict]:
    """``({level: (name, fresh mean over the meshes ``names``)} of the best baseline,
    {(mesh, baseline): real value})``. Means are over meshes of per-mesh means over draws, as
    for the model."""
    rows = json.loads((RESULTS / "baselines.json").read_text())["rows"]
    fresh = defaultdict(list)
    real = {}
    for r in rows:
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


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", type=Path, help="a model file or checkpoint (default: the bundled model)")
    parser.add_argument("--draws", type=int, default=3)
    parser.add_argument("--test-meshes", help="comma-separated subset of synthetic/test")
    parser.add_argument("--iterations", type=int, default=pipeline.DenoiseOptions().iterations,
                        help="vertex-update iterations (default: %(default)s, denoise's default)")
    parser.add_argument("--frame-averaging", choices=pipeline.FRAME_AVERAGING,
                        default=pipeline.DenoiseOptions().frame_averaging,
                        help="DenoiseOptions.frame_averaging (default: %(default)s, denoise's default)")
    parser.add_argument("--frame-rotations", type=int, default=pipeline.DenoiseOptions().frame_rotations,
                        help="orientations for --frame-averaging random (DenoiseOptions.frame_rotations; "
                             "default: %(default)s, denoise's default)")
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
                                      frame_rotations=args.frame_rotations, refinement=args.refinement)
    params, config, described = load_any(args.model)
    if config.multi_scale:
        parser.error(f"{described}: a multi-scale network; this benchmark scores the single-scale update of "
                     "denoise's default (experiments.unregistered scores multi-scale ones)")
    digest = model_sha256(args.model)
    pipeline.enable_compilation_cache()
    test = CNRDataset(root / "synthetic", "test")
    bilateral = baselines.get("bilateral")
    bilateral_params = {t["level"]: t["params"] for t in json.loads((RESULTS / "baselines.json").read_text())[
        "tuning"]["results"] if t["baseline"] == "bilateral"}
    rows = []

    def run(name, noisy, original, index, diagonal, level, draw, source):
        # What denoise does, with the raw normals kept for scoring: one network pass, not two.
        start = time.perf_counter()
        prepared = mesh.prepare(noisy)
        raw = pipeline.predict_normals(prepared, params, config, options)
        vertices = vertex_update.update_vertices(prepared.vertices, prepared.faces, raw, iterations=options.iterations)
        update_seconds = time.perf_counter() - start
        # What the adaptive refinement decides on (recorded for every refinement, outside the timing).
        flat = refinement.flat_share(vertices, prepared.faces)
        start_refinement = time.perf_counter()
        vertices = pipeline.refine_result(vertices, prepared.faces, options)
        result = prepared.to_trimesh(vertices, np.asarray(noisy.faces))
        seconds = update_seconds + time.perf_counter() - start_refinement
        truth = mesh.face_normals_and_areas(np.asarray(original.vertices), np.asarray(original.faces))[0]
        # Where the errors lie: the share of faces off by more than 10 degrees, ours and bilateral's.
        ours = metrics.angular_errors(result, original)
        classic = metrics.angular_errors(bilateral(noisy, **bilateral_params[level]), original)
        common = {"mesh": name, "faces": len(original.faces), "level": level, "draw": draw, "source": source}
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
        }
        rows.extend({"metric": k, "value": v, "unit": u, **common} for k, (v, u) in values.items())
        print(f"{name:12s} {level} {draw} noisy {values['angular_error_noisy'][0]:6.2f}  raw "
              f"{values['angular_error_raw_normals'][0]:6.2f}  after VU {values['angular_error'][0]:6.2f} deg"
              f"  ({seconds:.1f} s)", flush=True)

    names = args.test_meshes.split(",") if args.test_meshes else sorted(test.originals)
    for name in names:
        original = test.load_original(name)
        index, diagonal = metrics.SurfaceIndex(original), metrics.bounding_box_diagonal(original)
        for level in LEVELS:
            for pair in test.fresh_pairs(level, seed=2000 + LEVELS.index(level), draws=args.draws, names=[name]):
                run(name, pair.noisy, original, index, diagonal, level, pair.draw, "fresh")
    for pair in test:
        index, diagonal = metrics.SurfaceIndex(pair.original), metrics.bounding_box_diagonal(pair.original)
        run(pair.name, pair.noisy, pair.original, index, diagonal, pair.level, "file", "real")

    rows += bars(rows, names)
    extra = {"model": described, "sha256": digest, "network": {k: v for k, v in config.__dict__.items()},
             "draws": args.draws, "iterations": options.iterations, "frame_averaging": options.frame_averaging,
             "frame_rotations": options.frame_rotations, "refinement": options.refinement}
    path = write_results(args.name, rows, extra)
    (RESULTS / f"{args.name}.md").write_text(markdown(
        rows, f"{described}; {options.iterations} vertex-update iterations, frame averaging {options.frame_averaging}"
        + (f" ({options.frame_rotations} orientations)" if options.frame_averaging == "random" else "")
        + f", refinement {options.refinement}"))
    print(f"wrote {path} and {RESULTS / (args.name + '.md')}")
    return 0


def bars(rows: list[dict], names: list[str]) -> list[dict]:
    """One row per bar of the issue, with the model's value, the bar and whether it is met."""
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


def bars_table(rows: list[dict]) -> list[str]:
    """The Markdown table of the ``bar_*`` rows (used here, in the summary and in the model card)."""
    lines = ["| bar | level | model | bar | best baseline | met |", "|---|---|---|---|---|---|"]
    for r in rows:
        if r["metric"].startswith("bar_"):
            lines.append(f"| {r['metric'][4:]} {r['mesh']} | {r['level']} | {r['value']:.2f} | {r['bar']:.2f} | "
                         f"{r.get('best_baseline', 'paper')} | {'yes' if r['met'] else 'no'} |")
    return lines


def markdown(rows: list[dict], described: str) -> str:
    table = defaultdict(list)
    for r in rows:
        if not r["metric"].startswith("bar_"):
            table[(r["source"], r["mesh"], r["level"], r["metric"])].append(r["value"])
    keys = sorted({k[:3] for k in table}, key=lambda k: (k[0] != "fresh", k[2], k[1]))
    lines = ["# The shipped model on the test set", "", f"Model: {described}. Generated by "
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
