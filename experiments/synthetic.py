"""Train, then evaluate against the noisy input and tuned baselines, per mesh and noise level.

    python -m experiments.synthetic                       # procedural shapes, CPU-sized (< 15 min)
    python -m experiments.synthetic --data ../shared/meshes/synthetic
    python -m experiments.synthetic --config paper        # the reference's training setting
    python -m experiments.synthetic --config test         # seconds: checks the plumbing

The bundled model (``jaxdenoise.weights.load()``) is scored on the same test cases, with
``denoise``'s defaults and with the paper's pipeline, beside the network trained here.

Writes to the work folder (``runs/synthetic`` by default): ``config.json`` (the full
configuration), ``checkpoint.msgpack`` (resumed if present), ``model.msgpack`` (the trained
network, for ``jaxdenoise denoise --weights``), ``results.json``, ``results.md`` and ``results.svg``.
"""

from __future__ import annotations

import json
import sys
import textwrap
import time
from pathlib import Path
from typing import NamedTuple

from experiments import evaluation
from experiments.configs import (ExperimentConfig, OneLineParser, add_common_arguments, bundled, config_from_arguments,
                                 distribution_from_arguments, validate)
from jaxdenoise import pipeline, procedural, training, weights


def procedural_meshes(count: int, seed: int, faces: tuple[int, int], only=None) -> list[training.TrainingMesh]:
    """The procedural shapes (``only``: those at these positions, see
    :func:`jaxdenoise.procedural.procedural_dataset`)."""
    return [
        training.training_mesh(name, m, category=name.split("_")[0])
        for name, m in procedural.procedural_dataset(count, seed, *faces, only=only)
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


def load_test_meshes(config: ExperimentConfig) -> list:
    """The test meshes of :func:`load_data` alone."""
    if config.data is None:
        return procedural_meshes(config.procedural_test, config.procedural_seed + 1, config.procedural_test_faces)
    return load_data(config)[1]  # CNR: its training meshes are only listed and loaded below, in shares


class Share(NamedTuple):
    """What one process of several loads (:func:`load_share`).

    Attributes:
      fit: its share of the training meshes that validation leaves, ``fit[process::processes]``
        of the whole list in its order (:func:`jaxdenoise.training.distributed.share`).
      held_back: the validation meshes, on process 0 only (it alone validates), else empty.
      n_fit: the training meshes of all processes together.
    """

    fit: list
    held_back: list
    n_fit: int


def load_share(config: ExperimentConfig, process: int, processes: int) -> Share:
    """Process ``process`` of ``processes`` loads only its share of the training meshes: the
    validation split is decided on their positions (names), which cost nothing to list, and only
    the chosen meshes are built or read. With one process it is :func:`load_data`'s training
    meshes after :func:`jaxdenoise.training.split_validation`, mesh for mesh."""
    if config.data is None:
        positions = list(range(config.procedural_train))
    else:
        from jaxdenoise.datasets import CNRDataset

        positions = sorted(CNRDataset(config.data, "train").originals)  # load_cnr_meshes' order
    fit, held = training.split_validation(positions, config.validation_meshes, config.train.seed)
    if len(fit) < processes:
        raise ValueError(f"{len(fit)} training meshes cannot give each of {processes} processes one")
    mine = training.distributed.share(fit, process, processes)
    held = held if process == 0 else []
    if config.data is None:
        faces = config.procedural_train_faces
        loaded = procedural_meshes(config.procedural_train, config.procedural_seed, faces, only=set(mine + held))
        by_key = dict(zip(sorted(mine + held), loaded))  # built in position order
    else:
        by_key = {m.name: m for m in training.load_cnr_meshes(config.data, names=mine + held)}
    return Share([by_key[k] for k in mine], [by_key[k] for k in held], len(fit))


def bundled_steps() -> int:
    """The optimiser steps behind the bundled model: the sum over its training stages."""
    return sum(stage[1] for stage in bundled.STAGES)


def describe(config: ExperimentConfig, evaluate: bool = True) -> str:
    """What a run of ``config`` does, in one plain sentence (the first line it prints)."""
    train, a, b = config.train, config.procedural_train_faces, config.procedural_test_faces
    if config.data is None:
        fit = (f"{plural(config.procedural_train, 'procedural training shape')} of {a[0]:,}-{a[1]:,} faces "
               f"({config.validation_meshes} held back for validation)")
        test = f"{plural(config.procedural_test, 'procedural test shape')} of {b[0]:,}-{b[1]:,} faces"
    else:
        fit = f"the meshes of {Path(config.data) / 'train'} ({config.validation_meshes} held back for validation)"
        test = f"the meshes of {Path(config.data) / 'test'}" + (f" named {', '.join(config.test_names)}" if config.test_names else "")
    text = (f"This run trains a network for {train.steps:,} steps on {fit}, on {train.patch_faces:,}-face patches "
            f"with {train.sampled_faces:,} faces in the loss per step")
    if train.cascade_from:
        text += (f", each example first denoised by the network of {train.cascade_from} and the vertex update (the "
                 f"second stage of a cascade)")
    if not evaluate:
        return text + ", and stops there."
    names = ("every installed baseline" if config.baselines is None else
             "no baseline" if not config.baselines else "tuned " + ", ".join(config.baselines))
    return (text + f"; then it scores that network, the bundled model and {names} on {test} at noise level"
            f"{'s' if len(config.test_levels) > 1 else ''} {', '.join(config.test_levels)} "
            f"(mean angular error of the face normals, degrees).")


def wrap(text: str) -> str:
    """``text`` folded to the 100 columns of a terminal."""
    return textwrap.fill(text, 100, break_on_hyphens=False, break_long_words=False)


def duration(seconds: float) -> str:
    """``seconds`` in words: seconds under two minutes, minutes above."""
    return f"{seconds:.0f} s" if seconds < 120 else f"{seconds / 60:.0f} minutes"


def plural(count: int, word: str) -> str:
    return f"{count} {word}" + ("" if count == 1 else "s")


def estimate_line(estimate: dict | None, evaluate: bool, cascade: bool = False) -> str:
    """The estimate's line: the total and its two parts, and that it is an estimate (``cascade``:
    one that leaves out the first stage, whose cost no benchmark measures)."""
    if estimate is None:
        return "No time estimate: benchmarks/results/train.json is missing."
    total = estimate["total"] if evaluate else estimate["train"]
    parts = f"{duration(estimate['train'])} training" + (f", {duration(estimate['evaluate'])} tuning and scoring" if evaluate else "")
    line = (f"Estimated time on this machine: about {duration(total)} ({parts}); an estimate from the rates "
            "measured in benchmarks/results (train.json, core.json, baselines.json), longer on a loaded machine")
    # The first stage runs its network and the vertex update on every example the run builds.
    return line + (", and longer by the first stage of the cascade, which it leaves out." if cascade else ".")


def files_written(paths: dict) -> str:
    """The closing lines: every file the run wrote, one a line."""
    return "Files written:\n" + "\n".join(f"  {path}" for path in paths.values())


def train_and_evaluate(config: ExperimentConfig, workdir: str | Path, evaluate: bool = True,
                       distribution: training.distributed.Distribution | None = None) -> dict:
    """Trains (resuming a checkpoint in ``workdir``), evaluates it and the bundled model, writes
    the report; returns its summary. Prints what it will do and an estimate of how long first,
    the table and what it means after, and every file written last; the full config goes to
    ``workdir/config.json``. With ``evaluate=False`` it stops after training (and ``model.msgpack``)."""
    validate(config)
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    print(wrap(describe(config, evaluate)), flush=True)
    paths = {"config": workdir / "config.json"}
    paths["config"].write_text(json.dumps(training.config_to_dict(config), indent=2) + "\n")
    print(f"The full configuration is in {paths['config']}.", flush=True)
    pipeline.enable_compilation_cache()
    start = time.perf_counter()
    process, processes = training.distributed.process_and_count()
    if processes == 1:
        train_meshes, test = load_data(config)
        fit, held_back = training.split_validation(train_meshes, config.validation_meshes, config.train.seed)
        share = Share(fit, held_back, len(fit))
    else:  # each process loads only its share; process 0 the test meshes too, as it alone evaluates
        share = load_share(config, process, processes)
        train_meshes, test = share.fit + share.held_back, load_test_meshes(config) if process == 0 else []
    names = evaluation.chosen_baselines(config.baselines) if evaluate else []
    estimate = evaluation.estimate_seconds(config, [m.n_faces for m in train_meshes], [m.n_faces for m in test], names)
    print(wrap(estimate_line(estimate, evaluate, config.train.cascade_from is not None)), flush=True)
    fit, held_back = share.fit, share.held_back
    if config.scan_views:  # scans of the held-back meshes validate, so no scan of them is trained on
        fit = fit + training.scan_training_meshes(fit, config.scan_views, config.train.seed)
        held_back = held_back + training.scan_training_meshes(held_back, config.scan_views, config.train.seed)
    mine = "" if processes == 1 else f" (this process's share of {share.n_fit})"
    print(f"Training on {len(fit)} meshes{mine}, validating on {', '.join(m.name for m in held_back) or 'none'}; "
          f"testing on {len(test)} mesh{'' if len(test) == 1 else 'es'}.", flush=True)
    result = training.train(config.train, fit, held_back, workdir, distribution=distribution,
                            meshes_shared=processes > 1)
    train_seconds = time.perf_counter() - start
    if not training.distributed.is_writer():  # process 0 alone writes the model and evaluates
        return {"train_seconds": train_seconds, "history": result.history}
    paths["checkpoint"] = workdir / "checkpoint.msgpack"
    paths["model"] = weights.save_model(workdir / "model.msgpack", result.params, config.train.network)
    if not evaluate:
        print(files_written(paths))
        return {"train_seconds": train_seconds, "history": result.history, "paths": paths}

    print("Tuning the baselines and scoring every method on the test cases...", flush=True)
    if processes > 1:  # the baselines are tuned on the smallest of all training meshes
        train_meshes = load_data(config)[0]
    tuned = evaluation.tune_baselines(names, train_meshes, config.test_levels, config.tune_meshes, config.tune_grid,
                                      config.train.seed, config.train.noise_kind)
    cases = evaluation.cases_from_meshes(test, config.test_levels, config.train.seed, config.train.noise_kind)
    rows = evaluation.evaluate(cases, result.params, config.train.network, tuned, config.vertex_iterations,
                               config.inference_patch_faces)
    shipped_params, shipped_network = weights.load()
    rows += evaluation.evaluate_bundled(cases, shipped_params, shipped_network, config.vertex_iterations,
                                        config.inference_patch_faces)
    summary = evaluation.summarise(rows)
    notes = evaluation.comparison(rows, summary, config.train.steps, train_seconds, bundled_steps())
    meta = {
        "config": training.config_to_dict(config),
        "train_seconds": train_seconds,
        "total_seconds": time.perf_counter() - start,
        "estimate_seconds": estimate,
        "compiled_signatures": result.compiled_signatures,
        "final_validation": next((h["validation"] for h in reversed(result.history) if "validation" in h), None),
        "tuned_baselines": tuned,
        "bundled_model": {"sha256": weights.sha256(), "steps": bundled_steps(),
                          "network": training.config_to_dict(shipped_network)},
    }
    report = evaluation.write_report(workdir, rows, summary, meta, notes)
    paths.update(report)
    print()
    print(evaluation.method_table(summary, evaluation.TITLE, len(cases)))
    print(wrap(notes))
    print(f"\nFinished in {duration(meta['total_seconds'])}"
          + (f" (estimated: {duration(estimate['total'])})." if estimate else "."))
    print(files_written(paths))
    return {"summary": summary, "rows": rows, "paths": paths, **meta}


def parse_args(argv=None) -> tuple[ExperimentConfig, Path, bool, training.distributed.Distribution]:
    """The configuration, work folder and ``--train-only`` of the command line, every option
    checked before any work: a bad one exits with status 2 and one line naming it and its range."""
    parser = OneLineParser(prog="python -m experiments.synthetic", description=__doc__.split("\n\n")[0])
    add_common_arguments(parser, workdir="runs/synthetic")
    parser.add_argument("--patch-faces", type=int)
    parser.add_argument("--sampled-faces", type=int)
    parser.add_argument("--seed", type=int)
    parser.add_argument("--baselines", nargs="*", help="baselines to compare (none: skip)")
    parser.add_argument("--train-only", action="store_true", help="stop after training")
    args = parser.parse_args(argv)
    try:
        config = config_from_arguments(args)
        overrides = {k: v for k, v in {"patch_faces": args.patch_faces, "sampled_faces": args.sampled_faces,
                                       "seed": args.seed}.items() if v is not None}
        if overrides:
            config = config.replace_train(**overrides)
        if args.baselines is not None:
            config = config.replace(baselines=tuple(args.baselines))
        validate(config)
        distribution = distribution_from_arguments(args)
    except ValueError as error:
        parser.error(str(error))
    return config, Path(args.workdir), args.train_only, distribution


def main(argv=None) -> int:
    config, workdir, train_only, distribution = parse_args(argv)
    training.distributed.initialize(distribution)  # before JAX starts
    train_and_evaluate(config, workdir, evaluate=not train_only, distribution=distribution)
    return 0


if __name__ == "__main__":
    sys.exit(main())
