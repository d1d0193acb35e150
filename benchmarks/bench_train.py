"""Speed of a training step (forward and backward, Adam update) by patch size.

    python -m benchmarks.bench_train [--sizes 5000 10000 20000] [--sampled 4000] [--repeats 5]

Patches are grown breadth-first from a random face of a real training mesh (julius by default),
as :class:`jaxdenoise.training.examples.ExampleSource` does. Rows per size: the cold first step
(compile), the median of warm steps (a fresh rotation and fresh sampled rows each, as in
training), steps per second, and the numpy preparation of one example (noise, patch, hierarchy,
padding). Writes benchmarks/results/train.json. Skips (exit 0, no file) without the meshes.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from benchmarks.common import meshes_or_say_why, write_results


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--mesh", default="synthetic/train/original/julius.obj")
    parser.add_argument("--sizes", type=int, nargs="+", default=[5000, 10000, 20000])
    parser.add_argument("--sampled", type=int, nargs="+", default=[4000])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    root = meshes_or_say_why()
    if root is None:
        return 0

    import jax.numpy as jnp

    from jaxdenoise import io
    from jaxdenoise.training import TrainConfig, training_mesh
    from jaxdenoise.training.checkpoint import init_state
    from jaxdenoise.training.examples import ExampleSource
    from jaxdenoise.training.losses import make_optimizer, make_train_step, random_rotation, sample_rows

    path = root / args.mesh
    m = training_mesh(path.stem, io.load_mesh(path))
    rows_out = []
    for size in args.sizes:
        for sampled in args.sampled:
            config = TrainConfig(patch_faces=size, sampled_faces=sampled, levels=("n2",))
            source = ExampleSource([m], config)
            prep = []
            for k in range(3):
                start = time.perf_counter()
                example = source.build(k)
                prep.append(time.perf_counter() - start)
            optimizer = make_optimizer(config)
            state = init_state(config, optimizer)
            step = make_train_step(optimizer, config.network)
            rng = np.random.default_rng(0)
            params, opt_state = state.params, state.opt_state
            times = []
            for i in range(args.repeats + 1):
                rotation = jnp.asarray(random_rotation(rng), dtype=jnp.float32)
                rows, weights = sample_rows(example.valid, sampled, rng)
                start = time.perf_counter()
                params, opt_state, loss = step(
                    params, opt_state, jnp.asarray(example.features), example.hierarchy, rotation,
                    jnp.asarray(rows), jnp.asarray(example.targets[rows]), jnp.asarray(weights),
                )
                loss.block_until_ready()
                times.append(time.perf_counter() - start)
            warm = statistics.median(times[1:])
            common = {"mesh": path.stem, "faces": example.n_faces, "sampled_faces": sampled,
                      "nodes_padded": int(example.features.shape[0])}
            rows_out += [
                {"metric": "train_step_first", "value": round(times[0], 4), "unit": "s", **common},
                {"metric": "train_step_warm", "value": round(warm, 4), "unit": "s", "runs": [round(t, 4) for t in times[1:]], **common},
                {"metric": "train_steps_per_second", "value": round(1.0 / warm, 3), "unit": "1/s", **common},
                {"metric": "example_preparation", "value": round(statistics.median(prep), 4), "unit": "s", **common},
            ]
            print(f"{size:>6} faces, {sampled} sampled: first {times[0]:.2f} s, warm {warm:.3f} s "
                  f"({1 / warm:.2f} step/s), preparation {statistics.median(prep):.3f} s", flush=True)
    out = write_results("train", rows_out)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
