"""Does the model fit the meshes it was trained on better than new ones? Its raw normals on the
training, validation and test meshes under the same protocol.

    python -m benchmarks.bench_generalisation [--model PATH] [--levels n1,n2,n3]

The training loss cannot answer this: it is measured on 20k-face patches, under a random rotation,
with half of its faces drawn near creases. Here every mesh is whole and every face counts. For
each original of ``synthetic/train`` and ``synthetic/test`` and each level, one fresh noise draw
(seeded per mesh and level, never a draw the training saw, since training draws noise afresh at
every step) is denoised, and the mean angular error of the raw normals is recorded, over all
faces and near creases (over 20 degrees between two neighbours' clean normals), beside two
references that need no training: the noisy normals and the best k-pass neighbourhood mean of
them (k = 1-4, ``bench_mean_filter``). Meshes differ in how hard they are, so the comparison
between splits is the ratio of the model's error to that best mean filter's, per mesh.

The training meshes are split as the bundled lineage split them (``train.split_validation``,
3 meshes held back with seed 0: ``--validation-meshes``, ``--seed``): ``fit`` (trained on),
``validation`` (held back) and ``test``.

- The model's ratio far lower on ``fit`` than elsewhere: it has learnt its training meshes more
  than it has learnt to denoise (data-limited; more meshes or augmentation would help).
- About the same ratio everywhere: it is not overfitting; what it misses it misses on its
  training meshes too (capacity, optimisation or steps).

Writes ``benchmarks/results/generalisation.json`` (rows per mesh and level, and per split and
level: ``*_mean``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from benchmarks.bench_clean_input import normals_graph_and_creases
from benchmarks.bench_mean_filter import mean_filter_passes
from benchmarks.bench_quality import LEVELS, model_and_about
from benchmarks.common import meshes_or_say_why, result_name, write_results
from jaxdenoise import mesh, metrics, pipeline, train
from jaxdenoise.datasets import CNRDataset, fresh_pairs

SEED = 4000  # noise seeds 4000 + level index: draws no other benchmark uses
PASSES = 4


def split_names(root: Path, validation_meshes: int, seed: int) -> dict[str, list[str]]:
    """``{"fit": [...], "validation": [...], "test": [...]}``: mesh names per split."""
    # split_validation draws positions in train.load_cnr_meshes' list, which is sorted by name, so
    # the sorted names give the training's split without loading a mesh.
    training = sorted(CNRDataset(root / "synthetic", "train").originals)
    fit, held = train.split_validation(training, validation_meshes, seed)
    return {"fit": fit, "validation": held, "test": sorted(CNRDataset(root / "synthetic", "test").originals)}


def errors_on(params, config, clean, noisy) -> dict[str, float]:
    """The mean errors of the noisy normals, the best k-pass mean filter and the model's raw
    normals, over all faces and near creases. ``clean`` is
    ``bench_clean_input.normals_graph_and_creases`` of the original, computed once per mesh."""
    truth, g, near = clean
    noisy_normals = mesh.face_normals_and_areas(np.asarray(noisy.vertices), np.asarray(noisy.faces))[0]
    filtered = mean_filter_passes(noisy_normals, np.asarray(g.senders), np.asarray(g.receivers), PASSES)
    filter_errors = [metrics.angular_errors_of_normals(f, truth) for f in filtered]
    best = filter_errors[int(np.argmin([e.mean() for e in filter_errors]))]
    model = metrics.angular_errors_of_normals(pipeline.predict_normals(mesh.prepare(noisy), params, config), truth)
    noisy_errors = metrics.angular_errors_of_normals(noisy_normals, truth)
    # A mesh the mean filter restores exactly (a plane) has no ratio: None, not a division by zero.
    ratio = float(model.mean() / best.mean()) if best.mean() > 0 else None
    out = {"noisy": float(noisy_errors.mean()), "best_mean_filter": float(best.mean()),
           "raw_normals": float(model.mean()), "ratio_to_best_mean_filter": ratio}
    if near.any():
        out["raw_normals_near_creases"] = float(model[near].mean())
        out["best_mean_filter_near_creases"] = float(best[near].mean())
    return out


def noisy_version(name: str, original, level: str):
    """This benchmark's noise draw of ``original`` at ``level`` (seeded as
    ``CNRDataset.fresh_pairs`` seeds it, from the name, so it does not depend on which meshes run)."""
    return fresh_pairs([(name, original)], level, seed=SEED + LEVELS.index(level), draws=1)[0].noisy


def ratio_text(ratio: float | None) -> str:
    return "none (the filter is exact)" if ratio is None else f"{ratio:.3f}"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", type=Path, help="a model file or checkpoint (default: the bundled model)")
    parser.add_argument("--levels", default=",".join(LEVELS), help="comma-separated noise levels (default: n1,n2,n3)")
    parser.add_argument("--validation-meshes", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0, help="the split's seed (TrainConfig.seed)")
    parser.add_argument("--name", type=result_name, default="generalisation",
                        help="writes benchmarks/results/NAME.json (default: generalisation)")
    args = parser.parse_args(argv)
    levels = args.levels.split(",")
    unknown = [lv for lv in levels if lv not in LEVELS]
    if unknown:
        parser.error(f"unknown noise level(s) {unknown}; choose from {list(LEVELS)}")
    if args.validation_meshes < 0:
        parser.error(f"--validation-meshes must be 0 or more, got {args.validation_meshes}")
    root = meshes_or_say_why()
    if root is None:
        return 0
    pipeline.enable_compilation_cache()
    params, config, about = model_and_about(args.model)
    try:
        splits = split_names(root, args.validation_meshes, args.seed)
    except ValueError as error:  # more meshes held back than there are
        parser.error(str(error))
    datasets = {"train": CNRDataset(root / "synthetic", "train"), "test": CNRDataset(root / "synthetic", "test")}
    categories = train.manifest_categories(root / "synthetic")
    rows = []
    for split, names in splits.items():
        dataset = datasets["test" if split == "test" else "train"]
        per_level = {level: [] for level in levels}
        for name in names:
            # Each original is read, and its facet graph and creases found, once for every level.
            original = dataset.load_original(name)
            clean = normals_graph_and_creases(original)
            for level in levels:
                noisy = noisy_version(name, original, level)
                errors = errors_on(params, config, clean, noisy)
                per_level[level].append((categories.get(name), errors))
                common = {"mesh": name, "faces": len(original.faces), "level": level, "split": split,
                          "category": categories.get(name), **about}
                rows += [{"metric": key, "value": value, "unit": "1" if key.startswith("ratio") else "deg", **common}
                         for key, value in errors.items()]
                print(f"{split:10s} {name:14s} {level}  noisy {errors['noisy']:5.2f}  mean filter "
                      f"{errors['best_mean_filter']:5.2f}  model {errors['raw_normals']:5.2f}  ratio "
                      f"{ratio_text(errors['ratio_to_best_mean_filter'])}", flush=True)
        for level, per_mesh in per_level.items():
            # Per split and per split and category: the splits mix CAD, smooth and detailed meshes
            # differently, and the model gains far more over a mean filter on CAD meshes.
            groups = {None: [e for _, e in per_mesh]}
            for category in sorted({c for c, _ in per_mesh if c}):
                groups[category] = [e for c, e in per_mesh if c == category]
            for category, group in groups.items():
                for key in ("noisy", "best_mean_filter", "raw_normals", "ratio_to_best_mean_filter"):
                    values = [e[key] for e in group if e[key] is not None]
                    if not values:
                        continue
                    rows.append({"metric": f"{key}_mean", "value": float(np.mean(values)),
                                 "standard_error": float(np.std(values, ddof=1) / np.sqrt(len(values))) if len(values) > 1 else None,
                                 "unit": "1" if key.startswith("ratio") else "deg", "meshes": len(values),
                                 "mesh": f"{split}{'' if category is None else ' ' + category} ({len(values)} meshes)",
                                 "faces": None, "level": level, "split": split, "category": category, **about})
                print(f"{split:10s} {level} {category or 'all':8s}: model {np.mean([e['raw_normals'] for e in group]):.2f} "
                      f"deg, ratio to the best mean filter "
                      f"{np.mean([e['ratio_to_best_mean_filter'] for e in group if e['ratio_to_best_mean_filter'] is not None]):.3f} "
                      f"over {len(group)} meshes", flush=True)
    path = write_results(args.name, rows, {"splits": splits, "levels": levels, "noise_seed": SEED, **about})
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
