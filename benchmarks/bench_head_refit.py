"""Is the level-0 head the limit, or what the U-Net gives it? Refit the head alone, to
convergence, on a frozen U-Net.

    python -m benchmarks.bench_head_refit [--model PATH] [--examples 400] [--steps 1000]

The bundled model was trained end to end for 42,000 steps of 4,000 sampled faces, the last ones
at a learning rate of 1e-4 or less. Its head (one hidden layer of ``head_width`` and the blend of
filtered normals) may not have reached the best it can do with the U-Net's features. This
freezes the U-Net, caches what the head sees (``unet.apply(..., head_taps=...)``) on
``--examples`` training examples drawn as the lineage draws them (patches, fresh noise at
n1-n3, half of the loss faces near creases, a random sign choice of the frame: config
``he_signs``, new example seeds), and trains the head alone on them with Adam at a much larger
batch and learning rate than end-to-end training can afford on this CPU. The validation meshes
and draws are the lineage's (``train.validation_examples``; every face counts).

- Validation falling well below the bundled model's: the head was undertrained; training it
  longer or harder would pay.
- Validation staying where it is: the head is as good as the U-Net's features allow, and
  better normals need better features (a different network, or far more end-to-end training).

Writes ``benchmarks/results/head_refit.json`` (``--name``): the validation error and the mean
training loss on the cached rows for the bundled head and at every tenth of the refit, and
each validation example's error before and after.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import optax

from benchmarks.bench_quality import model_and_about
from benchmarks.common import meshes_or_say_why, result_name, write_results
from experiments.configs import he_signs
from jaxdenoise import frame as frames
from jaxdenoise import train, unet

# New example seeds, so that the cached examples are none that the lineage's stages drew.
EXAMPLE_SEED = 100


class HeadRows:
    """What the head sees on a set of rows, and the clean normals in the frame its output is in."""

    def __init__(self, inputs: list, bases: list, targets: list):
        self.inputs, self.bases, self.targets = (np.concatenate(a) for a in (inputs, bases, targets))
        self.sizes = np.array([len(t) for t in targets])

    def __len__(self) -> int:
        return len(self.targets)


def head_rows(params, network: unet.UNetConfig, examples, rows_of, flips) -> HeadRows:
    """:class:`HeadRows` of ``examples``, on the rows ``rows_of(example)`` picks, each example in
    the sign choice ``flips[i]`` of its frame."""

    @jax.jit
    def seen(features, hierarchy, flip):
        taps: dict = {}
        unet.apply(params, features, hierarchy, network, frame_rotation=flip, head_taps=taps)
        return taps["inputs"], taps["bases"], taps["axes"]

    inputs, bases, targets = [], [], []
    for example, flip in zip(examples, flips):
        x, b, axes = seen(jnp.asarray(example.features), example.hierarchy, jnp.asarray(flip))
        rows = rows_of(example)
        inputs.append(np.asarray(x)[rows])
        bases.append(np.asarray(b)[rows])
        targets.append((np.asarray(example.targets[rows]) @ np.asarray(axes).T).astype(np.float32))
    return HeadRows(inputs, bases, targets)


def make_angles(network: unet.UNetConfig):
    def angles(head, inputs, bases, targets):
        return train.angle_degrees(unet.level0_head(head, inputs, network, bases), targets)

    return angles


def per_example_means(angles: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    ends = np.cumsum(sizes)
    return np.array([angles[end - size:end].mean() for size, end in zip(sizes, ends)])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", type=Path, default=None, help="a model file (default: the bundled model)")
    parser.add_argument("--examples", type=int, default=400, help="training examples cached")
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--batch", type=int, default=16384, help="cached rows per step")
    parser.add_argument("--learning-rate", type=float, default=1e-3, help="Adam's, cosine-decayed to 0")
    parser.add_argument("--name", type=result_name, default="head_refit")
    args = parser.parse_args(argv)
    for option in ("examples", "steps", "batch"):
        if getattr(args, option) < 1:
            parser.error(f"--{option} must be at least 1, got {getattr(args, option)}")
    root = meshes_or_say_why()
    if root is None:
        return 0
    params, network, about = model_and_about(args.model)
    if network.frame == "local" or network.multi_scale:
        parser.error("the refit is for a single-scale network with a global frame (or none)")
    lineage = he_signs.get_config()
    config = lineage.train.replace(example_seed=EXAMPLE_SEED)
    meshes = train.load_cnr_meshes(root / "synthetic")
    fit, held_back = train.split_validation(meshes, lineage.validation_meshes, config.seed)

    start = time.perf_counter()
    rng = np.random.default_rng(EXAMPLE_SEED)
    source = train.ExampleSource(fit, config)
    examples = [source.build(k) for k in range(args.examples)]

    def loss_rows(example):
        rows, weights = train.sample_loss_rows(example, config, rng)
        return rows[weights > 0]

    flips = frames.AXIS_SIGNS[rng.integers(len(frames.AXIS_SIGNS), size=len(examples))]
    training = head_rows(params, network, examples, loss_rows, flips)
    validation_set = train.validation_examples(held_back, config)
    validation = head_rows(params, network, validation_set, lambda example: example.valid,
                           [np.eye(3, dtype=np.float32)] * len(validation_set))
    cache_seconds = time.perf_counter() - start
    print(f"cached {len(training)} training rows from {len(examples)} examples and {len(validation)} validation "
          f"rows in {cache_seconds:.0f} s", flush=True)

    angles = jax.jit(make_angles(network))
    optimizer = optax.adam(optax.cosine_decay_schedule(args.learning_rate, args.steps))

    @jax.jit
    def step(head, state, inputs, bases, targets):
        loss, grads = jax.value_and_grad(lambda h: jnp.mean(angles(h, inputs, bases, targets)))(head)
        updates, state = optimizer.update(grads, state, head)
        return optax.apply_updates(head, updates), state, loss

    def scores(head):
        per_example = per_example_means(np.asarray(angles(head, validation.inputs, validation.bases,
                                                          validation.targets)), validation.sizes)
        sample = slice(0, min(len(training), 200_000))
        training_loss = float(np.mean(np.asarray(angles(head, training.inputs[sample], training.bases[sample],
                                                        training.targets[sample]))))
        return float(per_example.mean()), training_loss, per_example

    bundled = params["head0"]
    before, before_loss, before_examples = scores(bundled)
    rows = [dict(metric="validation_error", value=before, unit="deg", mesh="validation", faces=None, step=0,
                 head="bundled"),
            dict(metric="training_loss_cached", value=before_loss, unit="deg", mesh="fit", faces=None, step=0,
                 head="bundled")]
    print(f"bundled head: validation {before:.3f}, cached training loss {before_loss:.3f}", flush=True)
    head, state = bundled, optimizer.init(bundled)
    checks = {max(1, round(args.steps * k / 10)) for k in range(1, 11)}
    for i in range(1, args.steps + 1):
        pick = rng.integers(len(training), size=args.batch)
        head, state, _ = step(head, state, training.inputs[pick], training.bases[pick], training.targets[pick])
        if i in checks:
            error, loss, after_examples = scores(head)
            print(f"step {i}: validation {error:.3f}, cached training loss {loss:.3f}", flush=True)
            rows += [dict(metric="validation_error", value=error, unit="deg", mesh="validation", faces=None, step=i,
                          head="refit"),
                     dict(metric="training_loss_cached", value=loss, unit="deg", mesh="fit", faces=None, step=i,
                          head="refit")]
    for example, error_before, error_after in zip(validation_set, before_examples, after_examples):
        rows += [dict(metric="validation_example_error", value=float(value), unit="deg", mesh=example.name,
                      faces=example.n_faces, level=example.level, head=which)
                 for which, value in (("bundled", error_before), ("refit", error_after))]
    rows.append(dict(metric="validation_change", value=error - before, unit="deg", mesh="validation", faces=None,
                     step=args.steps))
    path = write_results(args.name, rows, dict(
        about, examples=args.examples, training_rows=len(training), steps=args.steps, batch=args.batch,
        learning_rate=args.learning_rate, example_seed=EXAMPLE_SEED, cache_seconds=round(cache_seconds, 1),
        total_seconds=round(time.perf_counter() - start, 1)))
    print(f"validation {before:.3f} -> {error:.3f} degrees; wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
