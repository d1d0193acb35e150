"""Does the multi-scale vertex update itself help, given good normals? A check for figure 12.

    python -m benchmarks.bench_multiscale_pooled [--meshes joint,nicolo,screwdriver,armadillo]
    python -m benchmarks.bench_multiscale_pooled --normals clean    # the scheme's own floor

The bundled (single-scale) model predicts face normals for ``synthetic/test`` meshes with fresh
noise (one draw per level, the seeds of ``bench_baselines``); with ``--normals clean`` the face
normals are instead the clean mesh's own, the best any network could predict, so the results
measure what each update can reach at all from the noisy positions. The mesh is then updated

- ``single_scale``: eq. 6, 60 iterations (what ``denoise`` does);
- ``single_scale_120``: eq. 6, 120 iterations, as many as the multi-scale update takes;
- ``multi_scale_pooled``: eq. 9-10 with (80, 20, 20) iterations, coarsest first, where each
  coarse cluster's normal is the normalised mean of the predicted normals of its faces (the
  same clusters as the network's hierarchy).

If the multi-scale update is not better, a multi-scale network has to learn coarse normals better
than pooled fine ones before it can pay off. Writes ``benchmarks/results/multiscale_pooled.json``
(``multiscale_pooled_clean.json`` with clean normals): vertex distance to the clean surface over
the bounding-box diagonal, and mean angular error.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
import trimesh

from benchmarks.common import meshes_or_say_why, write_results
from jaxdenoise import mesh, metrics, pipeline, vertex_update, weights
from jaxdenoise.datasets import CNRDataset

LEVELS = ("n1", "n2", "n3")


def pooled(values: np.ndarray, cluster: np.ndarray, n: int) -> np.ndarray:
    sums = np.zeros((n, 3))
    np.add.at(sums, cluster, values)
    return sums / np.maximum(np.linalg.norm(sums, axis=1, keepdims=True), 1e-12)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--meshes", default="joint,nicolo,screwdriver,armadillo")
    parser.add_argument("--normals", choices=("model", "clean"), default="model",
                        help="the bundled model's predicted face normals (default) or the clean mesh's own")
    args = parser.parse_args(argv)
    root = meshes_or_say_why()
    if root is None:
        return 0
    params, config = weights.bundled_model()
    test = CNRDataset(root / "synthetic", "test")
    options = pipeline.DenoiseOptions()
    rows = []
    for name in args.meshes.split(","):
        original = test.load_original(name)
        for level in LEVELS:
            pair = next(iter(test.fresh_pairs(level, seed=2000 + LEVELS.index(level), draws=1, names=[name])))
            prepared = mesh.prepare(pair.noisy)
            inputs = pipeline.network_inputs(prepared.vertices, prepared.faces, options)
            if args.normals == "clean":
                normals = np.asarray(original.face_normals, dtype=np.float64)
            else:
                normals = pipeline.predict_normals(prepared, params, config, options)
            # Morton rows, as the hierarchy's clusters are.
            fine = normals[inputs.order]
            counts = [int(g.node_mask.sum()) for g in inputs.hierarchy.graphs]
            c0, c1 = (np.asarray(c)[:n] for c, n in zip(inputs.hierarchy.clusters, counts))
            level1 = pooled(fine, c0, counts[1])
            level2 = pooled(level1, c1, counts[2])
            faces = prepared.faces[inputs.order]
            results = {
                "single_scale": vertex_update.update_vertices(prepared.vertices, faces, fine, 60),
                "single_scale_120": vertex_update.update_vertices(prepared.vertices, faces, fine, 120),
                "multi_scale_pooled": vertex_update.multiscale_update(prepared.vertices, faces, [fine, level1, level2],
                                                                      [c0, c1], (80, 20, 20)),
            }
            for method, vertices in results.items():
                result = trimesh.Trimesh(prepared.to_caller_frame(vertices), np.asarray(pair.noisy.faces), process=False)
                common = {"mesh": name, "faces": len(original.faces), "level": level, "method": method,
                          "normals": args.normals}
                rows.append({"metric": "vertex_distance", "value": metrics.vertex_distance(result, original),
                             "unit": "bbox_diagonal", **common})
                rows.append({"metric": "angular_error", "value": metrics.mean_angular_error(result, original),
                             "unit": "deg", **common})
                print(f"{name:12s} {level} {method:20s} distance {1e3 * rows[-2]['value']:.3f}e-3  "
                      f"angle {rows[-1]['value']:.2f}", flush=True)
    result_name = "multiscale_pooled" if args.normals == "model" else "multiscale_pooled_clean"
    print(f"wrote {write_results(result_name, rows)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
