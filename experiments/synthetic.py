"""Train, then evaluate against the noisy input and tuned baselines, per mesh and noise level.

    python -m experiments.synthetic                       # procedural shapes, CPU-sized (< 15 min)
    python -m experiments.synthetic --data ../shared/meshes/synthetic
    python -m experiments.synthetic --config paper        # the reference's training setting
    python -m experiments.synthetic --config test         # seconds: checks the plumbing

Writes to the work folder (``runs/synthetic`` by default): ``checkpoint.msgpack`` (resumed if
present), ``model.msgpack`` (the trained network, for ``jaxdenoise denoise --weights``), ``results.json``, ``results.md`` and ``results.svg``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from experiments import evaluation
from experiments.configs import ExperimentConfig, add_common_arguments, config_from_arguments, distribution_from_arguments
from jaxdenoise import pipeline, procedural, training, weights


def procedural_meshes(count: int, seed: int, faces: tuple[int, int]) -> list[training.TrainingMesh]:
    return [
        training.training_mesh(name, m, category=name.split("_")[0])
        for name, m in procedural.procedural_dataset(count, seed, *faces)
    ]


def load_data(config: ExperimentConfig) -> tuple[list, list]:
    """``(training meshes, test meshes)``: CNR ``train/`` and ``test/``, or procedural shapes."""
    if config.data is None:
        faces = config.procedural_train_faces
        return (procedural_meshes(config.procedural_train, config.procedural_seed, faces),
                procedural_meshes(config.procedural_test, config.procedural_seed + 1, config.procedural_test_faces))
    from jaxdenoise.datasets import CNRDataset

    train_meshes = training.load_cnr_meshes(config.data)
    test_split = CNRDataset(config.data, "test", names=config.test_names)
    real: dict = {}
    for pair in test_split:
        real.setdefault(pair.name, {})[pair.level] = pair.noisy
    categories = training.manifest_categories(Path(config.data))
    test = [training.training_mesh(n, test_split.load_original(n), real.get(n), categories.get(n)) for n in sorted(test_split.originals)]
    return train_meshes, test


def train_and_evaluate(config: ExperimentConfig, workdir: str | Path, evaluate: bool = True,
                       distribution: training.distributed.Distribution | None = None) -> dict:
    """Trains (resuming a checkpoint in ``workdir``), evaluates, writes the report; returns its summary.

    With ``evaluate=False`` it stops after training (and writing ``model.msgpack``)."""
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    pipeline.enable_compilation_cache()
    start = time.perf_counter()
    train_meshes, test = load_data(config)
    fit, held_back = training.split_validation(train_meshes, config.validation_meshes, config.train.seed)
    print(f"training on {len(fit)} meshes, validating on {', '.join(m.name for m in held_back) or 'none'}; "
          f"testing on {len(test)} meshes", flush=True)
    result = training.train(config.train, fit, held_back, workdir, distribution=distribution)
    train_seconds = time.perf_counter() - start
    if not training.distributed.is_writer():  # process 0 alone writes the model and evaluates
        return {"train_seconds": train_seconds, "history": result.history}
    weights.save_model(workdir / "model.msgpack", result.params, config.train.network)
    if not evaluate:
        return {"train_seconds": train_seconds, "history": result.history}

    names = evaluation.chosen_baselines(config.baselines)
    tuned = evaluation.tune_baselines(names, train_meshes, config.test_levels, config.tune_meshes, config.tune_grid,
                                      config.train.seed, config.train.noise_kind)
    cases = evaluation.cases_from_meshes(test, config.test_levels, config.train.seed, config.train.noise_kind)
    rows = evaluation.evaluate(cases, result.params, config.train.network, tuned, config.vertex_iterations,
                               config.inference_patch_faces)
    summary = evaluation.summarise(rows)
    meta = {
        "config": training.config_to_dict(config),
        "train_seconds": train_seconds,
        "total_seconds": time.perf_counter() - start,
        "compiled_signatures": result.compiled_signatures,
        "final_validation": next((h["validation"] for h in reversed(result.history) if "validation" in h), None),
        "tuned_baselines": tuned,
    }
    paths = evaluation.write_report(workdir, rows, summary, meta)
    print(evaluation.markdown_table(rows, summary))
    print(f"wrote {', '.join(str(p) for p in paths.values())} in {meta['total_seconds']:.0f} s")
    return {"summary": summary, "rows": rows, "paths": paths, **meta}


def parse_args(argv=None) -> tuple[ExperimentConfig, Path, bool, training.distributed.Distribution]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_common_arguments(parser, workdir="runs/synthetic")
    parser.add_argument("--patch-faces", type=int)
    parser.add_argument("--sampled-faces", type=int)
    parser.add_argument("--seed", type=int)
    parser.add_argument("--baselines", nargs="*", help="baselines to compare (none: skip)")
    parser.add_argument("--train-only", action="store_true", help="stop after training")
    args = parser.parse_args(argv)
    config = config_from_arguments(args)
    overrides = {k: v for k, v in {"patch_faces": args.patch_faces, "sampled_faces": args.sampled_faces,
                                   "seed": args.seed}.items() if v is not None}
    if overrides:
        config = config.replace_train(**overrides)
    if args.baselines is not None:
        config = config.replace(baselines=tuple(args.baselines))
    return config, Path(args.workdir), args.train_only, distribution_from_arguments(args)


def main(argv=None) -> int:
    config, workdir, train_only, distribution = parse_args(argv)
    training.distributed.initialize(distribution)  # before JAX starts
    print(json.dumps(training.config_to_dict(config)), flush=True)
    train_and_evaluate(config, workdir, evaluate=not train_only, distribution=distribution)
    return 0


if __name__ == "__main__":
    sys.exit(main())
