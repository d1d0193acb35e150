"""Speed of a training step (forward and backward, Adam update) by patch size, and of batched
data-parallel steps by batch size and device count.

    python -m benchmarks.bench_train [--sizes 5000 10000 20000] [--sampled 4000] [--repeats 5]
    XLA_FLAGS=--xla_force_host_platform_device_count=2 python -m benchmarks.bench_train \
        --batches 1 2 4 --devices 1 2 --batch-patch-faces 5000

Patches are grown breadth-first from a random face of a real training mesh (julius by default),
as :class:`jaxdenoise.training.examples.ExampleSource` does. Rows per size: the cold first step
(compile), the median of warm steps (a fresh rotation and fresh sampled rows each, as in
training), steps per second, and the numpy preparation of one example (noise, patch, hierarchy,
padding). Rows by batch size B and device count D (``--batches``, ``--devices``): the warm
step of B patches of ``--batch-patch-faces`` faces split over D devices
(:mod:`jaxdenoise.training.distributed`), examples per second (B over that step), and the host's
assembly of the step's groups (concatenation, rotations, loss rows). On the CPU, devices forced
with ``XLA_FLAGS=--xla_force_host_platform_device_count`` share the same cores: those rows check
that the program runs, they are no speed claim (each says so). Writes
benchmarks/results/NAME.json (``--name``, default train). Skips (exit 0, no file) without the meshes.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from benchmarks.common import meshes_or_say_why, result_name, write_results


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--mesh", default="synthetic/train/original/julius.obj")
    parser.add_argument("--sizes", type=int, nargs="+", default=[5000, 10000, 20000])
    parser.add_argument("--sampled", type=int, nargs="+", default=[4000])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--batches", type=int, nargs="*", default=[], help="batch sizes of the batched rows")
    parser.add_argument("--devices", type=int, nargs="+", default=[1], help="device counts of the batched rows")
    parser.add_argument("--batch-patch-faces", type=int, default=5000)
    parser.add_argument("--batch-sampled", type=int, default=2000)
    parser.add_argument("--skip-single", action="store_true", help="only the batched rows")
    parser.add_argument("--name", type=result_name, default="train", help="results file name (default: train)")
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
    for size in [] if args.skip_single else args.sizes:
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
    rows_out += batched_rows(m, path.stem, args)
    out = write_results(args.name, rows_out)
    print(f"wrote {out}")
    return 0


def batched_rows(m, mesh_name: str, args) -> list[dict]:
    """The rows of batched steps by batch size and device count (see the module docstring)."""
    import jax

    from jaxdenoise.training import TrainConfig
    from jaxdenoise.training import batch as batches
    from jaxdenoise.training import distributed
    from jaxdenoise.training.checkpoint import init_state
    from jaxdenoise.training.examples import ExampleSource
    from jaxdenoise.training.losses import make_optimizer

    rows, built = [], []
    backend, available = jax.default_backend(), jax.local_device_count()
    for n_devices in args.devices:
        if n_devices > available:
            print(f"skipping {n_devices} devices: {available} available", flush=True)
            continue
        for batch in args.batches:
            if batch % n_devices:
                print(f"skipping batch {batch} on {n_devices} devices: it does not divide", flush=True)
                continue
            config = TrainConfig(patch_faces=args.batch_patch_faces, sampled_faces=args.batch_sampled,
                                 levels=("n2",), batch=batch, pool_size=max(8, batch))
            source = ExampleSource([m], config)
            while len(built) < batch:  # the same patches for every row
                built.append(source.build(len(built)))
            examples = built[:batch]
            hierarchies = [batches.host_hierarchy(e) for e in examples]
            optimizer = make_optimizer(config)
            parallel = distributed.DataParallel(config, optimizer, n_devices)
            state = init_state(config, optimizer)
            params, opt_state = parallel.replicate(state.params), parallel.replicate(state.opt_state)
            per = batch // n_devices
            parts = [slice(g * per, (g + 1) * per) for g in range(n_devices)]
            sizes = batches.padded_sizes(np.max([batches.real_sizes(hierarchies[p]) for p in parts], axis=0))
            rng = np.random.default_rng(0)
            times, assembly = [], []
            for _ in range(args.repeats + 1):
                start = time.perf_counter()
                groups = batches.stack([batches.make_group(examples[p], config, rng, sizes, hierarchies[p])
                                        for p in parts])
                assembly.append(time.perf_counter() - start)
                start = time.perf_counter()
                params, opt_state, loss = parallel.step(params, opt_state, parallel.put(groups))
                loss.block_until_ready()
                times.append(time.perf_counter() - start)
            warm = statistics.median(times[1:])
            common = {"mesh": mesh_name, "faces": sum(e.n_faces for e in examples), "patch_faces": args.batch_patch_faces,
                      "sampled_faces_per_patch": args.batch_sampled, "batch": batch, "devices": n_devices,
                      "backend": backend, "device_kind": jax.local_devices()[0].device_kind,
                      "nodes_padded_per_device": sizes[0][0], "xla_flags": os.environ.get("XLA_FLAGS", "")}
            if backend == "cpu" and n_devices > 1:
                common["note"] = ("forced host devices share the same CPU cores: a correctness check of the "
                                  "data-parallel program, not a speed claim")
            rows += [
                {"metric": "batch_step_first", "value": round(times[0], 4), "unit": "s", **common},
                {"metric": "batch_step_warm", "value": round(warm, 4), "unit": "s",
                 "runs": [round(t, 4) for t in times[1:]], **common},
                {"metric": "train_examples_per_second", "value": round(batch / warm, 3), "unit": "1/s", **common},
                {"metric": "batch_assembly", "value": round(statistics.median(assembly), 4), "unit": "s", **common},
            ]
            print(f"batch {batch} on {n_devices} {backend} device(s): first {times[0]:.2f} s, warm {warm:.3f} s, "
                  f"{batch / warm:.2f} examples/s, assembly {statistics.median(assembly):.3f} s", flush=True)
    return rows


if __name__ == "__main__":
    raise SystemExit(main())
