"""What a model does to a mesh that has no noise: its error floor.

    python -m benchmarks.bench_clean_input [--models PATH ...] [--test-meshes a,b]

A denoiser should leave a clean mesh (nearly) as it is. For each ``synthetic/test`` original,
this feeds the clean mesh itself to each model (model files or checkpoints; default: the bundled
model) and records the mean angular error of the raw normals against the mesh's own normals;
next to it, the raw-normal error on one fresh n1 draw (``bench_baselines``' seed). A floor near
the n1 error says the network blurs whatever it is given. Each error is also split between the
faces near a crease (an angle over 20 degrees between the clean normals of two facet-graph
neighbours, ``metrics.crease_angles``) and the rest.

Writes ``benchmarks/results/clean_input.json`` (``NAME.json`` with ``--name``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from benchmarks.common import meshes_or_say_why, result_name, subset, write_results
from benchmarks.quality_bars import after_first_stage, model_and_about, test_seed
from jaxdenoise import facet_graph, mesh, metrics, pipeline, routing
from jaxdenoise.datasets import CNRDataset


CREASE = 20.0  # degrees


def normals_graph_and_creases(original) -> tuple[np.ndarray, facet_graph.FacetGraph, np.ndarray]:
    """A clean mesh's face normals, its extended facet graph, and which faces lie next to a crease
    (over ``CREASE`` degrees to some neighbour in that graph)."""
    faces = np.asarray(original.faces)
    truth = mesh.face_normals_and_areas(np.asarray(original.vertices), faces)[0]
    g = facet_graph.facet_graph(faces, kind="extended")
    near = metrics.crease_angles(truth, np.asarray(g.senders), np.asarray(g.receivers)) > CREASE
    return truth, g, near


def raw_errors(params, config, noisy, truth_normals) -> np.ndarray:
    """The raw normals' errors of one network, or (``params`` None) of the bundled default: the
    last network of the route the input's reading picks, on what the ones before it left."""
    prepared = mesh.prepare(noisy)
    if params is None:
        route = routing.route_of(prepared.vertices, prepared.faces)
        *front, (params, config) = routing.stages(route)
        for stage in front:
            prepared = after_first_stage(prepared, stage, pipeline.DenoiseOptions())
    normals = pipeline.predict_normals(prepared, params, config)
    return metrics.angular_errors_of_normals(normals, truth_normals)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--models", type=Path, nargs="*", help="model files or checkpoints (default: bundled)")
    parser.add_argument("--test-meshes", help="comma-separated subset of synthetic/test")
    parser.add_argument("--name", type=result_name, default="clean_input",
                        help="the results file, benchmarks/results/NAME.json (default: clean_input, the bundled "
                             "model's, which the model card reads)")
    args = parser.parse_args(argv)
    root = meshes_or_say_why()
    if root is None:
        return 0
    pipeline.enable_compilation_cache()
    test = CNRDataset(root / "synthetic", "test")
    try:
        names = subset(args.test_meshes, test.originals, "--test-meshes")
    except ValueError as error:
        parser.error(str(error))
    models = []  # (params, config, what the rows say of the model)
    if not args.models:  # the bundled default, routed as denoise routes it
        models.append((None, None, {"model": "the bundled default, routed by the noise reading (jaxdenoise.routing)",
                                    "sha256": routing.hashes(), "routes": routing.described(),
                                    "head_sees_normal": None}))
    for path in args.models or []:
        params, config, about = model_and_about(path)
        models.append((params, config, {**about, "head_sees_normal": config.head_sees_normal}))
    rows = []
    for name in names:  # each mesh, its creases and its noise once, for every model
        original = test.load_original(name)
        faces = np.asarray(original.faces)
        truth, g, near = normals_graph_and_creases(original)
        noisy = next(iter(test.fresh_pairs("n1", seed=test_seed("n1"), draws=1, names=[name]))).noisy
        for params, config, about in models:
            common = {"mesh": name, "faces": len(faces), "model": about["model"], "sha256": about["sha256"],
                      "near_crease_share": float(near.mean())}
            line = f"{about['model']}: {name:12s}"
            for label, given in (("clean_input", original), ("n1", noisy)):
                errors = raw_errors(params, config, given, truth)
                for part, mask in (("", slice(None)), ("_near_creases", near), ("_away_from_creases", ~near)):
                    value = float(errors[mask].mean()) if errors[mask].size else float("nan")
                    rows.append({"metric": f"angular_error_raw_normals_{label}{part}", "value": value, "unit": "deg",
                                 **common})
                line += (f"  {label} {errors.mean():6.2f} (creases {errors[near].mean():6.2f}, "
                         f"away {errors[~near].mean():5.2f})")
            print(line, flush=True)
    path = write_results(args.name, rows, {"models": [about for _, _, about in models]})
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
