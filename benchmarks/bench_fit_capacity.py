"""Can the network beat a neighbourhood mean filter on a mesh at all? Fine-tune on a few meshes and
measure there.

    python -m benchmarks.bench_fit_capacity [--model PATH] [--meshes face,bumpy_cube] [--steps 600]

``bench_generalisation`` finds the bundled model no better than the best k-pass mean of the noisy
normals on smooth and detailed meshes, even on those it was trained on (ratio 0.95-1.05). Either
the network cannot do better there (its inputs or its capacity), or the training over 21 meshes
has not got it there (steps, optimisation). This tells them apart: it continues training the
model (the lineage's setting, ``experiments.configs.he_long.cosine_stage``: patches of 20k faces,
fresh noise at n1-n3 and a fresh rotation every step, cosine from ``--learning-rate``) on the
chosen training meshes only, then scores the raw normals on them again with
``bench_generalisation``'s draws (fresh noise, not the training's), before and after.

- The ratio falling well below 1: the network can beat the filter on these meshes; the joint
  training has not fitted them.
- The ratio staying near 1: more training of this network will not beat the filter there.

With ``--filter-blend K`` the network fine-tuned gains the blend of the noisy normal and its
1..K-pass neighbourhood means (``UNetConfig.filter_blend``, its weights starting at zero, so the
"before" rows are the start model's) and the results go to ``fit_capacity_blendK.json`` (as
they do for a start model that already blends): whether
offering the wide means lets the same 600 steps beat the filter where the plain head does not.

Writes ``benchmarks/results/fit_capacity.json`` (for a blending network, see :func:`results_name`).
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
from pathlib import Path

import numpy as np

from benchmarks.bench_clean_input import normals_graph_and_creases
from benchmarks.bench_generalisation import errors_on, noisy_version, ratio_text
from benchmarks.bench_quality import BUNDLED, LEVELS, load_any, model_sha256
from benchmarks.common import meshes_or_say_why, write_results
from experiments.configs.he_long import cosine_stage
from jaxdenoise import pipeline, train
from jaxdenoise.datasets import CNRDataset


def results_name(network) -> str:
    """``fit_capacity``, or for a blending network ``fit_capacity_blendK`` (``_bilateralB`` added
    where it blends bilateral passes too), so that no network's results overwrite another kind's."""
    if not network.filter_blend:
        return "fit_capacity"
    name = f"fit_capacity_blend{network.filter_blend}"
    return name + (f"_bilateral{network.blend_bilateral}" if network.blend_bilateral else "")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", type=Path, default=BUNDLED, help="the model file to start from (default: bundled)")
    parser.add_argument("--meshes", default="face,bumpy_cube", help="comma-separated synthetic/train originals")
    parser.add_argument("--steps", type=int, default=600)
    parser.add_argument("--learning-rate", type=float, default=1e-4)
    parser.add_argument("--filter-blend", type=int, default=0,
                        help="fine-tune with UNetConfig.filter_blend = K (0: the start model's network as it is)")
    args = parser.parse_args(argv)
    if args.filter_blend < 0:
        parser.error(f"--filter-blend must be 0 (off) or a number of passes >= 1, got {args.filter_blend}")
    if args.steps < 1:
        parser.error(f"--steps must be at least 1, got {args.steps}")
    if not args.learning_rate > 0:
        parser.error(f"--learning-rate must be positive, got {args.learning_rate}")
    root = meshes_or_say_why()
    if root is None:
        return 0
    names = args.meshes.split(",")
    dataset = CNRDataset(root / "synthetic", "train")
    missing = [n for n in names if n not in dataset.originals]
    if missing:
        parser.error(f"not in synthetic/train: {missing}; it has {sorted(dataset.originals)}")
    pipeline.enable_compilation_cache()
    before, network, described = load_any(args.model)
    if network.filter_blend and args.filter_blend:
        parser.error(f"{args.model} already blends {network.filter_blend} passes: leave out --filter-blend")
    tuned = network.replace(filter_blend=args.filter_blend) if args.filter_blend else network
    config = cosine_stage(str(args.model), steps=args.steps, learning_rate=args.learning_rate, example_seed=0).train
    # The model's own network (or it with the blend); no validation and no checkpoints on disk:
    # the scores below are the measure.
    config = dataclasses.replace(config, network=tuned, validation_every=0, checkpoint_every_s=1e9)
    meshes = train.load_cnr_meshes(root / "synthetic", names=names)
    with tempfile.TemporaryDirectory() as scratch:
        result = train.train(config, meshes, (), scratch, resume=False)
    losses = [h["loss"] for h in result.history if "loss" in h]
    about = {"fine_tune_steps": args.steps, "start_model": described, "sha256": model_sha256(args.model),
             "filter_blend": tuned.filter_blend}
    originals = {name: dataset.load_original(name) for name in names}
    clean = {name: normals_graph_and_creases(original) for name, original in originals.items()}
    noisy = {(name, level): noisy_version(name, original, level) for name, original in originals.items() for level in LEVELS}
    rows = []
    for label, params, scored in (("before", before, network), ("after", result.params, tuned)):
        for level in LEVELS:
            for name in names:
                errors = errors_on(params, scored, clean[name], noisy[name, level])
                common = {"mesh": name, "faces": len(originals[name].faces), "level": level, "when": label, **about}
                rows += [{"metric": key, "value": value, "unit": "1" if key.startswith("ratio") else "deg", **common}
                         for key, value in errors.items() if value is not None]
                print(f"{label:6s} {name:12s} {level}  mean filter {errors['best_mean_filter']:5.2f}  model "
                      f"{errors['raw_normals']:5.2f}  ratio {ratio_text(errors['ratio_to_best_mean_filter'])}", flush=True)
    window = max(1, len(losses) // 10)
    extra = {"meshes": names, "steps": args.steps, "learning_rate": args.learning_rate,
             "training_loss_first_tenth": float(np.mean(losses[:window])) if losses else None,
             "training_loss_last_tenth": float(np.mean(losses[-window:])) if losses else None,
             "filter_blend": tuned.filter_blend}
    # A blending network's results never overwrite the plain one's, whether it gained the blend here or had it.
    path = write_results(results_name(tuned), rows, extra)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
