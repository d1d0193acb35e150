"""Models on the held-back training meshes, per mesh and noise level: the selection set.

    python -m benchmarks.bench_validation_levels [--models PATH ...] [--first-stage PATH] [--name NAME]

Training validates on three training meshes held back from the fit (config ``bundled``: cad,
casting, sheep), one fresh draw per level, and logs their mean. This scores each model (model
files or checkpoints; default: the bundled model) on the very same draws, split by level, so a
candidate can be chosen per level without looking at the test set. With ``--first-stage``, every
draw first goes through that model and the vertex update (a cascade's second stages,
:mod:`jaxdenoise.training.cascade`); the first stage alone is then scored too.

Rows: the raw normals' mean angle (degrees) against the clean mesh, per model, mesh and level, and
per model and level over the meshes. Writes ``benchmarks/results/validation_levels.json``
(``NAME.json`` with ``--name``).
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from pathlib import Path

import numpy as np

from benchmarks.common import REPO, meshes_or_say_why, result_name, write_results
from benchmarks.quality_bars import model_and_about
from experiments.configs import get_config
from jaxdenoise import pipeline, training
from jaxdenoise.training import cascade, examples
from jaxdenoise.training.losses import example_error


def held_back_meshes(config) -> list:
    train_meshes = training.load_cnr_meshes(config.data)
    return training.split_validation(train_meshes, config.validation_meshes, config.train.seed)[1]


def score(params, network, draws, first_stage=None) -> list[dict]:
    """One row per draw: the raw normals' error of the model on it (after ``first_stage``)."""
    rows = []
    for m, level, noisy, face_ids, source in draws:
        seen = noisy if first_stage is None else cascade.first_stage(noisy, m.faces, face_ids, first_stage)
        example = training.make_example(seen, m.vertices, m.faces, face_ids, "extended", 0, m.name, level, source,
                                        border_channel=network.border_channel)
        rows.append({"mesh": m.name, "level": level, "faces": example.n_faces,
                     "value": example_error(params, example, network)})
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--models", type=Path, nargs="*", help="model files or checkpoints (default: bundled)")
    parser.add_argument("--first-stage", type=Path, help="a cascade's first stage in front of every model")
    parser.add_argument("--name", type=result_name, default="validation_levels")
    args = parser.parse_args(argv)
    root = meshes_or_say_why()
    if root is None:
        return 0
    pipeline.enable_compilation_cache()
    config = get_config("bundled").replace(data=str(root / "synthetic"))
    draws = list(examples.validation_draws(held_back_meshes(config), config.train))
    first = None
    models = [(None if path is None else Path(path)) for path in (args.models or [None])]
    if args.first_stage is not None:
        first = cascade.load_stage(str(args.first_stage))
        models = [args.first_stage, *models]
    rows = []
    for path in models:
        params, network, about = model_and_about(path)
        # The first stage is scored on the draws themselves; the models after it on its output.
        in_front = None if (first is None or path == args.first_stage) else first
        label = "bundled" if path is None else str(Path(path).resolve().relative_to(REPO)
                                                    if Path(path).resolve().is_relative_to(REPO) else path)
        if in_front is not None:
            label = f"{args.first_stage} -> {label}"
        per_level = defaultdict(list)
        for row in score(params, network, draws, in_front):
            per_level[row["level"]].append(row["value"])
            rows.append({"metric": "validation_raw_deg", "unit": "deg", **about, "model": label, **row})
        for level, values in per_level.items():
            rows.append({"metric": "validation_raw_deg", "unit": "deg", **about, "model": label, "mesh": "mean",
                         "level": level, "meshes": len(values), "value": float(np.mean(values))})
        print(label, " ".join(f"{level} {np.mean(v):.3f}" for level, v in per_level.items()),
              f"all {np.mean([x for v in per_level.values() for x in v]):.3f}", flush=True)
    path = write_results(args.name, rows, {"meshes": sorted({m.name for m, *_ in draws})})
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
