"""How well each Chamfer ground truth tells good normals from bad: the loss of a perfect result.

    python -m benchmarks.bench_chamfer_floor [--examples 3]

For the first training examples of the default (procedural) configuration of
``experiments.unregistered``, the Chamfer loss (eq. 7-8, every vertex and point, no sampling)
of the noisy patch left as it is, and after the vertex update (eq. 6, 60 iterations) driven by
its noisy normals and by its clean normals, for both ground truths of
``TrainConfig.chamfer_target``: ``surface`` (16,384 points drawn on the clean surface, no vertex
in common with the input) and ``vertices`` (the clean vertices). A loss that barely falls from
"no update" to "clean normals" gives training little to go on. Writes
``benchmarks/results/chamfer_floor.json``.
"""

from __future__ import annotations

import argparse
import sys

import jax.numpy as jnp

from benchmarks.common import write_results
from jaxdenoise import chamfer, train


def main(argv=None) -> int:
    from experiments import synthetic
    from experiments.configs import get_config

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--examples", type=int, default=3)
    args = parser.parse_args(argv)
    config = get_config("default")
    training, _ = synthetic.load_data(config)
    rows = []
    for target in ("surface", "vertices"):
        source = train.ExampleSource(training, config.train.replace(loss="chamfer", chamfer_target=target))
        for k in range(args.examples):
            example = source.build(k)
            data = train._device(example.unregistered)
            features = jnp.asarray(example.features)

            def loss_after(normals):
                return float(chamfer.unregistered_loss(normals, data.vertices, data.faces, data.face_mask,
                                                       data.target_points, data.target_mask, key=None, n_samples=None))

            mask = chamfer.vertex_mask(data.faces, data.face_mask, data.vertices.shape[0])
            values = {
                "no_update": float(chamfer.chamfer_loss(data.vertices, mask, data.target_points, data.target_mask,
                                                        key=None, n_samples=None)),
                "noisy_normals": loss_after(features[:, :3]),
                "clean_normals": loss_after(jnp.asarray(example.targets)),
            }
            for case, value in values.items():
                rows.append({"metric": f"chamfer_{case}", "value": value, "unit": "bbox_diagonal",
                             "mesh": example.name, "faces": example.n_faces, "level": example.level,
                             "target": target})
            print(f"{target:8s} {example.name:14s} {example.level}  " + "  ".join(
                f"{case} {1e3 * v:.2f}e-3" for case, v in values.items()), flush=True)
    print(f"wrote {write_results('chamfer_floor', rows)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
