"""Is the network more than a neighbourhood mean? Its raw normals against plain mean filters.

    python -m benchmarks.bench_mean_filter [--models PATH ...] [--test-meshes a,b] [--passes 4]

The simplest normal filter there is: replace each face's noisy normal by the normalised mean of
the normals of its facet-graph neighbourhood (the faces sharing a vertex with it, itself
included: the support of a FeaSt convolution), and repeat ``k`` times. For each ``synthetic/test``
original and level (one fresh draw, ``bench_baselines``' seeds) this records

- the mean angular error of the model's raw normals and of the k-pass mean, k = 1..``--passes``,
  over all faces and split between the faces near a crease (over 20 degrees between two
  neighbours' clean normals) and the rest;
- the mean angle between the model's normals and those of the best k-pass mean on that mesh: how
  far the network is from being that filter.

A trained denoiser that keeps sharp features should beat every k-pass mean near creases by far.

Writes ``benchmarks/results/mean_filter.json``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from benchmarks.bench_clean_input import normals_graph_and_creases
from benchmarks.bench_quality import LEVELS, load_any, model_sha256
from benchmarks.common import meshes_or_say_why, write_results
from jaxdenoise import mesh, metrics, pipeline
from jaxdenoise.datasets import CNRDataset



def mean_filter_passes(normals: np.ndarray, senders: np.ndarray, receivers: np.ndarray, passes: int) -> list[np.ndarray]:
    """``passes`` arrays ``[n, 3]``: the unit normals after 1, 2, ... passes of the neighbourhood
    mean over the edges ``senders -> receivers`` (each face counted once in its own neighbourhood)."""
    n = normals.shape[0]
    has_self = np.zeros(n, dtype=bool)
    has_self[receivers[senders == receivers]] = True
    out, current = [], np.asarray(normals, dtype=np.float64)
    for _ in range(passes):
        summed = np.zeros_like(current)
        np.add.at(summed, receivers, current[senders])
        summed[~has_self] += current[~has_self]
        length = np.linalg.norm(summed, axis=1, keepdims=True)
        current = np.where(length > 0, summed / np.maximum(length, 1e-300), current)
        out.append(current)
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--models", type=Path, nargs="*", help="model files or checkpoints (default: bundled)")
    parser.add_argument("--test-meshes", help="comma-separated subset of synthetic/test")
    parser.add_argument("--passes", type=int, default=4)
    args = parser.parse_args(argv)
    if args.passes < 1:
        parser.error(f"--passes must be at least 1, got {args.passes}")
    root = meshes_or_say_why()
    if root is None:
        return 0
    pipeline.enable_compilation_cache()
    test = CNRDataset(root / "synthetic", "test")
    names = args.test_meshes.split(",") if args.test_meshes else sorted(test.originals)
    models = []
    for path in args.models or [None]:
        params, config, described = load_any(path)
        models.append((params, config, {"model": described, "sha256": model_sha256(path)}))
    rows = []
    for name in names:
        original = test.load_original(name)
        faces = np.asarray(original.faces)
        truth, g, near = normals_graph_and_creases(original)
        senders, receivers = np.asarray(g.senders), np.asarray(g.receivers)
        parts = (("", slice(None)), ("_near_creases", near), ("_away_from_creases", ~near))
        for level in LEVELS:
            noisy = next(iter(test.fresh_pairs(level, seed=2000 + LEVELS.index(level), draws=1, names=[name]))).noisy
            noisy_normals = mesh.face_normals_and_areas(np.asarray(noisy.vertices), faces)[0]
            filtered = mean_filter_passes(noisy_normals, senders, receivers, args.passes)
            filter_errors = [metrics.angular_errors_of_normals(f, truth) for f in filtered]
            best = int(np.argmin([e.mean() for e in filter_errors]))
            common = {"mesh": name, "faces": len(faces), "level": level, "near_crease_share": float(near.mean())}
            for k, errors in enumerate(filter_errors, start=1):
                for part, mask in parts:
                    rows.append({"metric": f"angular_error_mean_filter{part}", "value": float(errors[mask].mean()),
                                 "unit": "deg", "passes": k, **common})
            for params, config, about in models:
                normals = pipeline.predict_normals(mesh.prepare(noisy), params, config)
                errors = metrics.angular_errors_of_normals(normals, truth)
                for part, mask in parts:
                    rows.append({"metric": f"angular_error_raw_normals{part}", "value": float(errors[mask].mean()),
                                 "unit": "deg", **about, **common})
                gap = metrics.angular_errors_of_normals(normals, filtered[best])
                rows.append({"metric": "angle_to_best_mean_filter", "value": float(gap.mean()), "unit": "deg",
                             "passes": best + 1, **about, **common})
                print(f"{about['model']}: {name:12s} {level}  model {errors.mean():5.2f} "
                      f"(creases {errors[near].mean():5.2f})  best mean filter k={best + 1} "
                      f"{filter_errors[best].mean():5.2f} (creases {filter_errors[best][near].mean():5.2f})  "
                      f"model-to-filter {gap.mean():5.2f}", flush=True)
    path = write_results("mean_filter", rows, {"models": [about for _, _, about in models], "passes": args.passes})
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
