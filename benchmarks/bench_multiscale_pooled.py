"""Does the multi-scale vertex update itself help, given good normals? A check for figure 12.

    python -m benchmarks.bench_multiscale_pooled [--meshes joint,nicolo,screwdriver,armadillo]
    python -m benchmarks.bench_multiscale_pooled --normals clean    # the scheme's own floor
    python -m benchmarks.bench_multiscale_pooled --normals clean --procedural
    python -m benchmarks.bench_multiscale_pooled --normals clean --noise smooth   # low-frequency noise
    python -m benchmarks.bench_multiscale_pooled --split train --schedules 80-20-20,10-5-15 --single 15,60

The bundled (single-scale) model predicts face normals for ``synthetic/test`` meshes with fresh
noise (one draw per level, the seeds of ``bench_baselines``); with ``--normals clean`` the face
normals are instead the clean mesh's own, the best any network could predict, so the results
measure what each update can reach at all from the noisy positions; ``--procedural`` takes
instead the test cases of the CPU-sized ``python -m experiments.unregistered`` (its procedural
test shapes and noise draws, no files needed). The mesh is then updated

- ``single_scale``: eq. 6, 60 iterations (the paper's; ``denoise`` runs ``pipeline.DENOISE_ITERATIONS``);
- ``single_scale_120``: eq. 6, 120 iterations, as many as the multi-scale update takes;
- ``multi_scale_pooled``: eq. 9-10 with (80, 20, 20) iterations, coarsest first, where each
  coarse cluster's normal is the normalised mean of the predicted normals of its faces (the
  same clusters as the network's hierarchy);
- ``multi_scale_pooled_20_20_60``: the same with (20, 20, 60).

(The defaults; ``--single`` and ``--schedules`` set other counts, named ``single_scale_N`` and
``multi_scale_pooled_A_B_C``.)

If the multi-scale update is not better, a multi-scale network has to learn coarse normals better
than pooled fine ones before it can pay off. Writes ``benchmarks/results/multiscale_pooled.json``
(``multiscale_pooled_clean.json`` with clean normals, ``..._procedural.json`` on the procedural
cases; ``_smooth`` is appended with ``--noise smooth``): vertex distance to the clean surface over
the bounding-box diagonal, and mean angular error.

``--noise smooth`` replaces each case's noise with low-frequency noise of the same level
(:func:`jaxdenoise.noise.displacements`, kind ``"smooth"``: bumps 4-5 edges wide), the kind of
error the multi-scale update was designed for (paper 6.5), to see whether it pays off there.

``--split train`` chooses instead of measuring: it runs on all 24 training meshes (one fresh draw
per level, seeds 6000 + level index, which no other benchmark uses) so that the test set does
not pick the schedule; ``--schedules 80-20-20,10-5-15`` and ``--single 15,60`` name the
multi-scale schedules (coarsest level first) and single-scale counts compared. The means over the
cases and the best of each kind are rows too; ``_train`` is appended to the file's name. (The
bundled model was trained on 21 of these meshes, so its normals there are better than on new
ones; ``bench_inference_options`` chose ``denoise``'s iteration count the same way.)
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
import trimesh

from benchmarks.bench_inference_options import whole_numbers
from benchmarks.common import meshes_or_say_why, write_results
from experiments.configs import multiscale_schedules as schedules
from jaxdenoise import mesh, metrics, noise, pipeline, vertex_update, weights
from jaxdenoise.datasets import CNRDataset

LEVELS = ("n1", "n2", "n3")
DEFAULT_MESHES = "joint,nicolo,screwdriver,armadillo"
TRAIN_SEED = 6000  # noise seeds 6000 + level index on the training meshes: draws no other benchmark uses
PAPER_SCHEDULE = (80, 20, 20)
PAPER_ITERATIONS = 60


def method_name(iterations: int | tuple[int, ...]) -> str:
    """The row name of a single-scale count or a multi-scale schedule; the paper's settings keep
    the names of the rows committed before the choice was configurable."""
    if isinstance(iterations, tuple):
        return "multi_scale_pooled" + ("" if iterations == PAPER_SCHEDULE else "_" + "_".join(map(str, iterations)))
    return "single_scale" + ("" if iterations == PAPER_ITERATIONS else f"_{iterations}")


def pooled(values: np.ndarray, cluster: np.ndarray, n: int) -> np.ndarray:
    sums = np.zeros((n, 3))
    np.add.at(sums, cluster, values)
    return sums / np.maximum(np.linalg.norm(sums, axis=1, keepdims=True), 1e-12)


def cnr_cases(names):
    """``(name, level, noisy, original)`` of CNR test meshes, one fresh draw per level (the seeds of
    ``bench_baselines``); None (said why) without the meshes."""
    root = meshes_or_say_why()
    if root is None:
        return None
    test = CNRDataset(root / "synthetic", "test")
    out = []
    for name in names:
        original = test.load_original(name)
        for level in LEVELS:
            pair = next(iter(test.fresh_pairs(level, seed=2000 + LEVELS.index(level), draws=1, names=[name])))
            out.append((name, level, pair.noisy, original))
    return out


def train_cases():
    """``(name, level, noisy, original)`` on every training mesh, one fresh draw per level (seeds
    ``TRAIN_SEED`` + level index); None (said why) without the meshes."""
    root = meshes_or_say_why()
    if root is None:
        return None
    train = CNRDataset(root / "synthetic", "train")
    out = []
    for name in sorted(train.originals):
        original = train.load_original(name)
        for level in LEVELS:
            pair = next(iter(train.fresh_pairs(level, seed=TRAIN_SEED + LEVELS.index(level), draws=1, names=[name])))
            out.append((name, level, pair.noisy, original))
    return out


def procedural_cases():
    """The test cases of ``python -m experiments.unregistered`` (default configuration)."""
    from experiments import evaluation, synthetic
    from experiments.configs import get_config

    config = get_config("default")
    _, test = synthetic.load_data(config)
    return [(c.name, c.level, c.noisy, c.original)
            for c in evaluation.cases_from_meshes(test, config.test_levels, config.train.seed)]


def means_and_best(rows: list[dict], common: dict) -> list[dict]:
    """Per method, the mean of each metric over the cases; then, for single- and multi-scale
    alike, the method with the lowest mean vertex distance and the one with the lowest mean
    angular error (printed as a table)."""
    methods = list(dict.fromkeys(r["method"] for r in rows))
    out = []
    means = {}
    for method in methods:
        for metric, unit in (("vertex_distance", "bbox_diagonal"), ("angular_error", "deg")):
            values = [r["value"] for r in rows if r["method"] == method and r["metric"] == metric]
            means[method, metric] = float(np.mean(values))
            out.append({"metric": metric + "_mean", "value": means[method, metric], "unit": unit, "mesh": "all",
                        "faces": None, "level": "all", "method": method, "cases": len(values), **common})
        print(f"mean {method:32s} distance {1e3 * means[method, 'vertex_distance']:.3f}e-3  "
              f"angle {means[method, 'angular_error']:.3f}")
    for kind in ("single_scale", "multi_scale_pooled"):
        of_kind = [m for m in methods if m.startswith(kind)]
        for metric, unit in (("vertex_distance", "bbox_diagonal"), ("angular_error", "deg")):
            best = min(of_kind, key=lambda m: means[m, metric])
            out.append({"metric": f"best_{metric}_mean", "value": means[best, metric], "unit": unit, "mesh": "all",
                        "faces": None, "level": "all", "method": best, "kind": kind, **common})
            print(f"best {kind} by {metric}: {best} ({means[best, metric]:.6g})")
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--meshes", help="comma-separated CNR test meshes (default: joint,nicolo,screwdriver,armadillo)")
    parser.add_argument("--normals", choices=("model", "clean"), default="model",
                        help="the bundled model's predicted face normals (default) or the clean mesh's own")
    parser.add_argument("--procedural", action="store_true",
                        help="the test cases of the CPU-sized unregistered experiment instead of CNR meshes")
    parser.add_argument("--noise", choices=("dataset", "smooth"), default="dataset",
                        help="the cases' own noise (default: CNR's model, fresh draws) or low-frequency "
                             "noise of the same level drawn on the clean mesh")
    parser.add_argument("--split", choices=("test", "train"), default="test",
                        help="CNR test meshes (default) or every training mesh, to choose a schedule on")
    parser.add_argument("--schedules", type=schedules, default=[PAPER_SCHEDULE, (20, 20, 60)],
                        help="multi-scale iterations per level, coarsest first (default: 80-20-20,20-20-60)")
    parser.add_argument("--single", type=whole_numbers, default=[PAPER_ITERATIONS, 120],
                        help="single-scale iteration counts (default: 60,120)")
    args = parser.parse_args(argv)
    if args.procedural and (args.meshes or args.split == "train"):
        parser.error("--procedural uses the unregistered experiment's own test shapes, not --meshes or --split")
    if args.split == "train" and args.meshes:
        parser.error("--split train runs on every training mesh; --meshes names test meshes")
    # The model is needed only for its normals.
    params, config = weights.bundled_model() if args.normals == "model" else (None, None)
    if args.procedural:
        cases = procedural_cases()
    elif args.split == "train":
        cases = train_cases()
    else:
        cases = cnr_cases((args.meshes or DEFAULT_MESHES).split(","))
    if cases is None:
        return 0
    if args.noise == "smooth":
        cases = [(name, level, noise.add_noise(original, level, kind="smooth", seed=3000 + index), original)
                 for index, (name, level, _, original) in enumerate(cases)]
    options = pipeline.DenoiseOptions()
    rows = []
    for name, level, noisy, original in cases:
        prepared = mesh.prepare(noisy)
        inputs = pipeline.network_inputs(prepared.vertices, prepared.faces, options)
        if args.normals == "clean":
            normals = np.asarray(original.face_normals, dtype=np.float64)
        else:
            normals = pipeline.predict_normals(prepared, params, config, options)
        # Morton rows, as the hierarchy's clusters are.
        fine = normals[inputs.order]
        counts = [int(g.node_mask.sum()) for g in inputs.hierarchy.graphs]
        c0, c1 = (np.asarray(c)[:n] for c, n in zip(inputs.hierarchy.clusters, counts))
        level1 = pooled(fine, c0, counts[1])
        level2 = pooled(level1, c1, counts[2])
        faces = prepared.faces[inputs.order]
        results = {method_name(count): vertex_update.update_vertices(prepared.vertices, faces, fine, count)
                   for count in args.single}
        results.update({method_name(schedule): vertex_update.multiscale_update(
            prepared.vertices, faces, [fine, level1, level2], [c0, c1], schedule) for schedule in args.schedules})
        for method, vertices in results.items():
            result = trimesh.Trimesh(prepared.to_caller_frame(vertices), np.asarray(noisy.faces), process=False)
            common = {"mesh": name, "faces": len(original.faces), "level": level, "method": method,
                      "normals": args.normals, "noise": args.noise}
            rows.append({"metric": "vertex_distance", "value": metrics.vertex_distance(result, original),
                         "unit": "bbox_diagonal", **common})
            rows.append({"metric": "angular_error", "value": metrics.mean_angular_error(result, original),
                         "unit": "deg", **common})
            print(f"{name:12s} {level} {method:20s} distance {1e3 * rows[-2]['value']:.3f}e-3  "
                  f"angle {rows[-1]['value']:.2f}", flush=True)
    rows += means_and_best(rows, {"normals": args.normals, "noise": args.noise, "split": args.split})
    result_name = "multiscale_pooled" + ("_clean" if args.normals == "clean" else "") + (
        "_procedural" if args.procedural else "") + ("_smooth" if args.noise == "smooth" else "") + (
        "_train" if args.split == "train" else "")
    print(f"wrote {write_results(result_name, rows)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
