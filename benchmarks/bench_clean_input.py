"""What a model does to a mesh that has no noise: its error floor.

    python -m benchmarks.bench_clean_input [--models PATH ...] [--test-meshes a,b]

A denoiser should leave a clean mesh (nearly) as it is. For each ``synthetic/test`` original,
this feeds the clean mesh itself to each model (model files or checkpoints; default: the bundled
model) and records the mean angular error of the raw normals against the mesh's own normals;
next to it, the raw-normal error on one fresh n1 draw (``bench_baselines``' seed). A floor near
the n1 error says the network blurs whatever it is given.

Writes ``benchmarks/results/clean_input.json``.
"""

from __future__ import annotations

import argparse
import hashlib
from pathlib import Path

import numpy as np

from benchmarks.bench_quality import BUNDLED, load_any
from benchmarks.common import meshes_or_say_why, write_results
from jaxdenoise import mesh, metrics, pipeline
from jaxdenoise.datasets import CNRDataset


def raw_error(params, config, noisy, truth_normals) -> float:
    normals = pipeline.predict_normals(mesh.prepare(noisy), params, config)
    return float(metrics.angular_errors_of_normals(normals, truth_normals).mean())


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--models", type=Path, nargs="*", help="model files or checkpoints (default: bundled)")
    parser.add_argument("--test-meshes", help="comma-separated subset of synthetic/test")
    args = parser.parse_args(argv)
    root = meshes_or_say_why()
    if root is None:
        return 0
    pipeline.enable_compilation_cache()
    test = CNRDataset(root / "synthetic", "test")
    names = args.test_meshes.split(",") if args.test_meshes else sorted(test.originals)
    rows, models = [], []
    for path in args.models or [None]:
        params, config, described = load_any(path)
        digest = hashlib.sha256((path or BUNDLED).read_bytes()).hexdigest()
        models.append({"model": described, "sha256": digest, "head_sees_normal": config.head_sees_normal})
        for name in names:
            original = test.load_original(name)
            truth = mesh.face_normals_and_areas(np.asarray(original.vertices), np.asarray(original.faces))[0]
            noisy = next(iter(test.fresh_pairs("n1", seed=2000, draws=1, names=[name]))).noisy
            common = {"mesh": name, "faces": len(original.faces), "model": described, "sha256": digest}
            clean, n1 = raw_error(params, config, original, truth), raw_error(params, config, noisy, truth)
            rows.append({"metric": "angular_error_raw_normals_clean_input", "value": clean, "unit": "deg", **common})
            rows.append({"metric": "angular_error_raw_normals_n1", "value": n1, "unit": "deg", **common})
            print(f"{described}: {name:12s} clean input {clean:6.2f}  n1 {n1:6.2f} deg", flush=True)
    path = write_results("clean_input", rows, {"models": models})
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
