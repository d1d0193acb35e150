"""How much a trained network's first FeaSt layer uses its assignment.

    python -m benchmarks.bench_assignment [--models PATH ...] [--mesh part_Lp]

FeaSt (paper eq. 1-2) weighs each neighbour's features by a softmax q over M = 9 weight matrices.
With q uniform (1/9 each) the layer is a plain mean over the neighbourhood and cannot tell the
two sides of a crease apart. For each model (model files or checkpoints; default: the bundled
model) on one clean ``synthetic/test`` mesh, in the network's own input frame, this records over
the real edges of the first layer (``down0``): the mean of the largest q, the share of edges
whose largest q exceeds 0.5, the mean standard deviation of the logits over m, and the spread of
the trained ``u`` and ``v`` (initialised at 0.05 or ``UNetConfig.assignment_init_std``).

Writes ``benchmarks/results/assignment.json``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from benchmarks.bench_quality import load_any, model_sha256
from benchmarks.common import meshes_or_say_why, write_results
from jaxdenoise import feast, frame, graph, mesh, pipeline
from jaxdenoise.datasets import CNRDataset


def first_layer_assignment(params, config, vertices, faces) -> np.ndarray:
    """``[n_real_edges, M]`` the softmax q of ``down0`` on every real edge."""
    inputs = pipeline.network_inputs(vertices, faces)
    g0 = graph.to_device(inputs.hierarchy).graphs[0]
    features = jnp.asarray(inputs.features)
    if config.frame == "principal_axes":  # what unet.apply feeds the layer
        features = frame.to_frame(features, frame.principal_axes(features[:, 3:6], g0.node_mask))
    logits = feast.assignment_logits(params["down0"], features, g0, config.assignment)
    real = np.asarray(g0.node_mask)[np.asarray(g0.receivers)]
    return np.asarray(jax.nn.softmax(logits, axis=-1))[real], np.asarray(logits)[real]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--models", type=Path, nargs="*", help="model files or checkpoints (default: bundled)")
    parser.add_argument("--mesh", default="part_Lp")
    args = parser.parse_args(argv)
    root = meshes_or_say_why()
    if root is None:
        return 0
    original = CNRDataset(root / "synthetic", "test").load_original(args.mesh)
    prepared = mesh.prepare(original)
    rows = []
    for path in args.models or [None]:
        params, config, described = load_any(path)
        q, logits = first_layer_assignment(params, config, prepared.vertices, prepared.faces)
        common = {"mesh": args.mesh, "faces": prepared.n_faces, "model": described,
                  "sha256": model_sha256(path), "layer": "down0",
                  "uniform": 1.0 / q.shape[1]}
        values = {"assignment_max_q_mean": (float(q.max(axis=1).mean()), "probability"),
                  "assignment_edges_max_q_above_half": (float((q.max(axis=1) > 0.5).mean()), "fraction"),
                  "assignment_logit_std_over_m": (float(logits.std(axis=1).mean()), "logit"),
                  "assignment_u_std": (float(np.std(params["down0"]["u"])), "weight"),
                  "assignment_v_std": (float(np.std(params["down0"].get("v", np.nan))), "weight")}
        rows += [{"metric": k, "value": v, "unit": u, **common} for k, (v, u) in values.items()]
        print(described, {k: round(v, 3) for k, (v, _) in values.items()}, flush=True)
    path = write_results("assignment", rows)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
