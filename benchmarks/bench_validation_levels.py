"""Models on the held-back training meshes, per mesh and noise level: the selection set.

    python -m benchmarks.bench_validation_levels [--models PATH ...] [--first-stage PATH] [--passes K] [--no-creases]
        [--name NAME]

Training validates on three training meshes held back from the fit (config ``bundled``: cad,
casting, sheep), one fresh draw per level, and logs their mean. This scores each model (model
files or checkpoints; default: the bundled model) on the very same draws, split by level, so a
candidate can be chosen per level without looking at the test set. With ``--first-stage``, every
draw first goes through that model and the vertex update (a cascade's second stages,
:mod:`jaxdenoise.training.cascade`); the first stage alone is then scored too. With ``--passes K``,
each model is also scored run again on its own output (network and vertex update, then the network
once more), up to K passes in all: rows with ``passes`` 1 to K.

Rows ``validation_after_update_deg``: the face normals of the draw after the model's vertex update,
the mesh the pipeline keeps before its refinement. The raw normals of a second pass are the
network's view of the first pass's updated mesh, so a pass is weighed against the one before it
on these rows, not on the raw ones (a network that returns its input exactly gains by the update
alone on the raw rows).

Rows: the raw normals' mean angle (degrees) against the clean mesh, per model, mesh and level, and
per model and level over the meshes. Unless ``--no-creases``, also the research arms' crease error
(:func:`experiments.evaluation.crease_errors`): the raw normals on the clean CAD training meshes
themselves, next to their creases and away from them, per mesh and on average, so that a stage
can be weighed against the arms on the creases too, still without a test-set look. With
``--plain-neighbours``, a model with neighbour weights (``UNetConfig.neighbour_weights``) is scored
a second time with its learned weights set to a plain mean (``r = 0``, label ``MODEL (plain
neighbours)``): what the weights themselves add. Writes ``benchmarks/results/validation_levels.json``
(``NAME.json`` with ``--name``).
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from pathlib import Path
from typing import Sequence

import numpy as np

from benchmarks.common import REPO, meshes_or_say_why, positive_int, result_name, write_results
from benchmarks.quality_bars import model_and_about
from experiments import evaluation
from experiments.configs import get_config
from jaxdenoise import pipeline, training
from jaxdenoise.training import cascade, examples
from jaxdenoise.training.losses import example_error


def score(params, network, meshes, train: training.TrainConfig, in_front: Sequence = ()) -> list[dict]:
    """One row per validation draw of ``meshes``: the raw normals' error of the model on it, as
    training validates (:func:`jaxdenoise.training.examples.validation_examples`), after the stages
    ``in_front`` (``(params, network)`` pairs, each with its vertex update) where given; for a
    network with the noise channel also the draw's ``noise_reading``, what that channel read."""
    # The draws depend on the run's seed, levels and patch size only; the network decides the
    # border channel, and the stages in front what the examples hold.
    train = train.replace(network=network, frame_sign_flips=False)
    rows = []
    for e in examples.validation_examples(meshes, train, list(in_front)):
        row = {"mesh": e.name, "level": e.level, "faces": e.n_faces, "value": example_error(params, e, network)}
        if network.noise_channel:  # the draw's noise reading, the network's last input column
            row["noise_reading"] = float(e.features[0, -1])
        rows.append(row)
    return rows


def after_update(params, network, meshes, train: training.TrainConfig, in_front: Sequence = (),
                 passes: int = 1) -> list[dict]:
    """One row per validation draw of ``meshes`` (the draws of :func:`score`) and pass 1 to
    ``passes``: the face normals' mean angle (degrees) against the clean mesh after the stages
    ``in_front`` and then this model that many times, each with its vertex update, on the draw's
    faces (its patch). Each draw's chain of stages runs once for all the passes."""
    stages = list(in_front) + [(params, network)] * passes
    return [{"mesh": d["mesh"], "level": d["level"], "faces": d["faces"], "passes": k,
             "value": d["values"][len(in_front) + k - 1]}
            for d in evaluation.errors_after_stages(meshes, train, stages) for k in range(1, passes + 1)]


def crease_rows(params, network, meshes) -> list[dict]:
    """The crease error of :func:`experiments.evaluation.crease_errors` on the clean ``meshes``, as
    the research arms score it: per mesh ``near`` and ``away``, then each part's mean over the
    meshes that have one."""
    creases = evaluation.crease_errors(params, network, meshes, evaluation.CREASE_DEGREES)
    rows = []
    for name, errors in creases.items():
        for part in ("near", "away"):
            value = errors[part]
            rows.append({"metric": f"clean_cad_{part}_creases_deg", "unit": "deg", "mesh": name, "faces": errors["faces"],
                         "crease_faces": errors["crease_faces"], "value": None if np.isnan(value) else value})
    for part in ("near", "away"):
        if values := evaluation.crease_part_values(creases, part):
            rows.append({"metric": f"clean_cad_{part}_creases_deg", "unit": "deg", "mesh": "mean",
                         "meshes": len(values), "value": float(np.mean(values))})
    return rows


def plain_neighbours(params: dict) -> dict:
    """``params`` with every neighbour weight's ``r`` at zero: each convolution's plain mean."""
    return {k: plain_neighbours(v) if isinstance(v, dict) else (np.zeros_like(v) if k == "r" else v)
            for k, v in params.items()}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--models", type=Path, nargs="*", help="model files or checkpoints (default: bundled)")
    parser.add_argument("--first-stage", type=Path, help="a cascade's first stage in front of every model")
    parser.add_argument("--passes", type=positive_int, default=1,
                        help="also score each model run again on its own output, up to this many passes in all")
    parser.add_argument("--no-creases", action="store_true",
                        help="leave out the crease error on the clean CAD training meshes")
    parser.add_argument("--plain-neighbours", action="store_true",
                        help="also score each model with neighbour weights with those weights set to a plain mean")
    parser.add_argument("--name", type=result_name, default="validation_levels")
    args = parser.parse_args(argv)
    root = meshes_or_say_why()
    if root is None:
        return 0
    pipeline.enable_compilation_cache()
    config = get_config("bundled").replace(data=str(root / "synthetic"))
    train_meshes = training.load_cnr_meshes(config.data)
    held_back = training.split_validation(train_meshes, config.validation_meshes, config.train.seed)[1]
    # All CAD training meshes, held back or not, as the research arms score them.
    cad = [] if args.no_creases else [m for m in train_meshes if m.category == "cad"]
    # The first stage is scored on the draws themselves, then every model on its output.
    models = [(path, None) for path in (args.models or [None])]
    if args.first_stage is not None:
        models = [(args.first_stage, None)] + [(path, str(args.first_stage)) for path, _ in models]
    runs = []
    for path, in_front in models:
        params, network, about = model_and_about(path)
        label = "bundled" if path is None else str(path.resolve().relative_to(REPO)
                                                    if path.resolve().is_relative_to(REPO) else path)
        if in_front is not None:
            label = f"{in_front} -> {label}"
        runs.append((label, params, network, about, in_front))
        if args.plain_neighbours and network.neighbour_weights != "uniform":
            runs.append((f"{label} (plain neighbours)", plain_neighbours(params), network, about, in_front))
    rows = []
    for label, params, network, about, in_front in runs:
        front = [] if in_front is None else [cascade.load_stage(in_front)]
        after = after_update(params, network, held_back, config.train, front, args.passes)
        for passes in range(1, args.passes + 1):
            per_level = defaultdict(list)
            again = [(params, network)] * (passes - 1)
            shown = label if passes == 1 else f"{label} x{passes}"
            for row in score(params, network, held_back, config.train, front + again):
                per_level[row["level"]].append(row["value"])
                rows.append({"metric": "validation_raw_deg", "unit": "deg", **about, "model": label, "passes": passes,
                             **row})
            for level, values in per_level.items():
                rows.append({"metric": "validation_raw_deg", "unit": "deg", **about, "model": label, "passes": passes,
                             "mesh": "mean", "level": level, "meshes": len(values), "value": float(np.mean(values))})
            updated = defaultdict(list)
            for row in (r for r in after if r["passes"] == passes):
                updated[row["level"]].append(row["value"])
                rows.append({"metric": "validation_after_update_deg", "unit": "deg", **about, "model": label, **row})
            for level, values in updated.items():
                rows.append({"metric": "validation_after_update_deg", "unit": "deg", **about, "model": label,
                             "passes": passes, "mesh": "mean", "level": level, "meshes": len(values),
                             "value": float(np.mean(values))})
            creases = ""
            if cad and in_front is None and passes == 1:  # a later stage sees no clean mesh as such
                found = crease_rows(params, network, cad)
                rows += [{**r, **about, "model": label} for r in found]
                creases = " ".join(f"{r['metric'].split('_')[2]} creases {r['value']:.2f}" for r in found
                                   if r["mesh"] == "mean")
            print(shown, " ".join(f"{level} {np.mean(v):.3f}" for level, v in per_level.items()),
                  f"all {np.mean([x for v in per_level.values() for x in v]):.3f}", creases, "| after the update",
                  " ".join(f"{level} {np.mean(v):.3f}" for level, v in updated.items()), flush=True)
    path = write_results(args.name, rows, {"meshes": sorted(m.name for m in held_back)})
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
