"""Why the shipped network works in a principal-axis frame: fitting one fixed example.

    python -m benchmarks.bench_rotation_fit [--steps 400]
    python -m benchmarks.bench_rotation_fit --steps 1200 --settings no_rotation rotation_in_frame --name rotation_fit_long

One training example (fandisk from ``synthetic/train``, fresh n2 noise, one fixed draw) and a
freshly initialised network, trained by the same jitted step as ``jaxdenoise.train`` (Adam 1e-3,
4,000 sampled faces) in three settings:

- ``no_rotation``: the paper's network (absolute coordinates), the example as it is;
- ``rotation``: the paper's network, a fresh random rotation every step (as training does);
- ``rotation_in_frame``: a fresh random rotation every step, the network in the principal-axis
  frame of the example (``UNetConfig(frame="principal_axes")``, :mod:`jaxdenoise.frame`).

A network that can fit the first but not the second is limited by having to learn rotation
invariance, not by capacity. Writes ``benchmarks/results/rotation_fit.json``: the loss every 25
steps and the final mean angle over every face of the unrotated example.
"""

from __future__ import annotations

import argparse
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np
import optax

from benchmarks.common import meshes_or_say_why, result_name, write_results
from jaxdenoise import io, noise, train, unet

SETTINGS = {"no_rotation": ("none", False), "rotation": ("none", True), "rotation_in_frame": ("principal_axes", True)}


def near_sharp_edges(example, degrees: float = 20.0) -> np.ndarray:
    """``[n_valid]`` bool: faces with a graph neighbour whose clean normal differs by more than
    ``degrees`` (a sharp feature within a ring; ``Example.crease``)."""
    return example.crease[example.valid] > degrees


def face_errors(params, example, network) -> np.ndarray:
    out = np.asarray(train._predict(params, jnp.asarray(example.features), example.hierarchy, network))
    rows = example.valid
    return np.asarray(train.angle_degrees(jnp.asarray(out[rows]), jnp.asarray(example.targets[rows])))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--mesh", default="fandisk")
    parser.add_argument("--settings", nargs="+", choices=tuple(SETTINGS), default=list(SETTINGS))
    parser.add_argument("--name", type=result_name, default="rotation_fit", help="the results file: benchmarks/results/NAME.json")
    args = parser.parse_args(argv)
    root = meshes_or_say_why()
    if root is None:
        return 0
    original = io.load_mesh(next((root / "synthetic/train/original").glob(f"{args.mesh}.*")))
    vertices, faces = np.asarray(original.vertices), np.asarray(original.faces)
    offset = noise.displacements(vertices, faces, noise.level_strength("n2"), "normal", np.random.default_rng(0))
    example = train.make_example(vertices + offset, vertices, faces, name=args.mesh, level="n2")
    config = train.TrainConfig()
    edgy = near_sharp_edges(example)
    rows = []
    for setting in args.settings:
        frame, rotate = SETTINGS[setting]
        network = unet.UNetConfig(frame=frame)
        params = unet.init_params(jax.random.key(0), network)
        optimizer = optax.adam(config.learning_rate)
        opt_state = optimizer.init(params)
        step = train.make_train_step(optimizer, network)
        rng = np.random.default_rng(1)
        start = time.perf_counter()
        curve = []
        for i in range(args.steps):
            arguments = list(train.step_arguments(example, config, rng))
            if not rotate:
                arguments[2] = jnp.eye(3)
            params, opt_state, loss = step(params, opt_state, *arguments)
            if i % 25 == 0 or i == args.steps - 1:
                curve.append((i + 1, float(loss)))
        final = train.example_error(params, example, network)
        errors = face_errors(params, example, network)
        common = {"mesh": args.mesh, "faces": example.n_faces, "level": "n2", "setting": setting, "steps": args.steps}
        rows.append({"metric": "final_angular_error_raw_normals", "value": final, "unit": "deg", **common,
                     "loss_curve": curve, "seconds": time.perf_counter() - start})
        rows.append({"metric": "final_error_near_sharp_edges", "value": float(errors[edgy].mean()), "unit": "deg",
                     "share_of_faces": float(edgy.mean()), **common})
        rows.append({"metric": "final_error_away_from_sharp_edges", "value": float(errors[~edgy].mean()),
                     "unit": "deg", **common})
        print(f"{setting:18s} final {final:6.2f} deg (near sharp edges {errors[edgy].mean():.2f}, away "
              f"{errors[~edgy].mean():.2f})  curve {[round(v, 2) for _, v in curve[-4:]]}", flush=True)
    print(f"wrote {write_results(args.name, rows)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
