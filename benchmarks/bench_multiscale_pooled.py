"""Does the multi-scale vertex update itself help, given good normals? A check for figure 12.

    python -m benchmarks.bench_multiscale_pooled [--meshes joint,nicolo,screwdriver,armadillo]
    python -m benchmarks.bench_multiscale_pooled --normals clean    # the scheme's own floor
    python -m benchmarks.bench_multiscale_pooled --normals clean --procedural
    python -m benchmarks.bench_multiscale_pooled --normals clean --noise smooth   # low-frequency noise

The bundled (single-scale) model predicts face normals for ``synthetic/test`` meshes with fresh
noise (one draw per level, the seeds of ``bench_baselines``); with ``--normals clean`` the face
normals are instead the clean mesh's own, the best any network could predict, so the results
measure what each update can reach at all from the noisy positions; ``--procedural`` takes
instead the test cases of the CPU-sized ``python -m experiments.unregistered`` (its procedural
test shapes and noise draws, no files needed). The mesh is then updated

- ``single_scale``: eq. 6, 60 iterations (the paper's; ``denoise`` runs ``pipeline.DENOISE_ITERATIONS``);
- ``single_scale_120``: eq. 6, 120 iterations, as many as the multi-scale update takes;
- ``multi_scale_pooled``: eq. 9-10 with (80, 20, 20) iterations, coarsest first, where each
  coarse cluster's normal is the normalised mean of the predicted normals of its faces (the
  same clusters as the network's hierarchy);
- ``multi_scale_pooled_20_20_60``: the same with (20, 20, 60).

If the multi-scale update is not better, a multi-scale network has to learn coarse normals better
than pooled fine ones before it can pay off. Writes ``benchmarks/results/multiscale_pooled.json``
(``multiscale_pooled_clean.json`` with clean normals, ``..._procedural.json`` on the procedural
cases; ``_smooth`` is appended with ``--noise smooth``): vertex distance to the clean surface over
the bounding-box diagonal, and mean angular error.

``--noise smooth`` replaces each case's noise with low-frequency noise of the same level
(:func:`jaxdenoise.noise.displacements`, kind ``"smooth"``: bumps 4-5 edges wide), the kind of
error the multi-scale update was designed for (paper 6.5), to see whether it pays off there.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
import trimesh

from benchmarks.common import meshes_or_say_why, write_results
from jaxdenoise import mesh, metrics, noise, pipeline, vertex_update, weights
from jaxdenoise.datasets import CNRDataset

LEVELS = ("n1", "n2", "n3")
DEFAULT_MESHES = "joint,nicolo,screwdriver,armadillo"


def pooled(values: np.ndarray, cluster: np.ndarray, n: int) -> np.ndarray:
    sums = np.zeros((n, 3))
    np.add.at(sums, cluster, values)
    return sums / np.maximum(np.linalg.norm(sums, axis=1, keepdims=True), 1e-12)


def cnr_cases(names):
    """``(name, level, noisy, original)`` of CNR test meshes, one fresh draw per level (the seeds of
    ``bench_baselines``); None (said why) without the meshes."""
    root = meshes_or_say_why()
    if root is None:
        return None
    test = CNRDataset(root / "synthetic", "test")
    out = []
    for name in names:
        original = test.load_original(name)
        for level in LEVELS:
            pair = next(iter(test.fresh_pairs(level, seed=2000 + LEVELS.index(level), draws=1, names=[name])))
            out.append((name, level, pair.noisy, original))
    return out


def procedural_cases():
    """The test cases of ``python -m experiments.unregistered`` (default configuration)."""
    from experiments import evaluation, synthetic
    from experiments.configs import get_config

    config = get_config("default")
    _, test = synthetic.load_data(config)
    return [(c.name, c.level, c.noisy, c.original)
            for c in evaluation.cases_from_meshes(test, config.test_levels, config.train.seed)]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--meshes", help="comma-separated CNR test meshes (default: joint,nicolo,screwdriver,armadillo)")
    parser.add_argument("--normals", choices=("model", "clean"), default="model",
                        help="the bundled model's predicted face normals (default) or the clean mesh's own")
    parser.add_argument("--procedural", action="store_true",
                        help="the test cases of the CPU-sized unregistered experiment instead of CNR meshes")
    parser.add_argument("--noise", choices=("dataset", "smooth"), default="dataset",
                        help="the cases' own noise (default: CNR's model, fresh draws) or low-frequency "
                             "noise of the same level drawn on the clean mesh")
    args = parser.parse_args(argv)
    if args.procedural and args.meshes:
        parser.error("--meshes names CNR test meshes; --procedural uses the unregistered experiment's own")
    # The model is needed only for its normals.
    params, config = weights.bundled_model() if args.normals == "model" else (None, None)
    cases = procedural_cases() if args.procedural else cnr_cases((args.meshes or DEFAULT_MESHES).split(","))
    if cases is None:
        return 0
    if args.noise == "smooth":
        cases = [(name, level, noise.add_noise(original, level, kind="smooth", seed=3000 + index), original)
                 for index, (name, level, _, original) in enumerate(cases)]
    options = pipeline.DenoiseOptions()
    rows = []
    for name, level, noisy, original in cases:
        prepared = mesh.prepare(noisy)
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
            # Fewer coarse iterations and the single-scale update's 60 at the finest level.
            "multi_scale_pooled_20_20_60": vertex_update.multiscale_update(
                prepared.vertices, faces, [fine, level1, level2], [c0, c1], (20, 20, 60)),
        }
        for method, vertices in results.items():
            result = trimesh.Trimesh(prepared.to_caller_frame(vertices), np.asarray(noisy.faces), process=False)
            common = {"mesh": name, "faces": len(original.faces), "level": level, "method": method,
                      "normals": args.normals, "noise": args.noise}
            rows.append({"metric": "vertex_distance", "value": metrics.vertex_distance(result, original),
                         "unit": "bbox_diagonal", **common})
            rows.append({"metric": "angular_error", "value": metrics.mean_angular_error(result, original),
                         "unit": "deg", **common})
            print(f"{name:12s} {level} {method:20s} distance {1e3 * rows[-2]['value']:.3f}e-3  "
                  f"angle {rows[-1]['value']:.2f}", flush=True)
    result_name = "multiscale_pooled" + ("_clean" if args.normals == "clean" else "") + (
        "_procedural" if args.procedural else "") + ("_smooth" if args.noise == "smooth" else "")
    print(f"wrote {write_results(result_name, rows)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
