"""Where a training run stands: a checkpoint's network on the two real noisy test pairs.

Mean angular error (degrees) of the network's raw normals and of the mesh after 60 vertex-update
iterations, on synthetic/test/noisy/sharp_sphere_n3 and nicolo_n2 against their originals,
beside the best tuned baseline on the same files (read from ``baselines.json``, which
``bench_baselines`` wrote). A progress measure for the training issue, not the shipped model's
evaluation (that needs the fresh-noise test set at every level).

    python -m benchmarks.bench_checkpoint experiments/checkpoints/cnr_paper/checkpoint.msgpack
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from flax import serialization

from benchmarks.common import RESULTS, meshes_or_say_why, write_results
from jaxdenoise import io, metrics, mesh, pipeline, train, unet

PAIRS = {"sharp_sphere_n3": "sharp_sphere", "nicolo_n2": "nicolo"}


def checkpoint_params(path: Path) -> tuple[dict, unet.UNetConfig, int]:
    run = train.saved_run(serialization.msgpack_restore(path.read_bytes()))
    return run.params, run.network, run.step


def best_baseline(mesh_name: str) -> tuple[str, float] | None:
    path = RESULTS / "baselines.json"
    if not path.exists():
        return None
    rows = [r for r in json.loads(path.read_text())["rows"]
            if r["source"] == "real" and r["mesh"] == mesh_name and r["metric"] == "angular_error"
            and r["baseline"] != "noisy"]
    best = min(rows, key=lambda r: r["value"], default=None)
    return None if best is None else (best["baseline"], best["value"])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("checkpoint", type=Path)
    args = parser.parse_args(argv)
    root = meshes_or_say_why()
    if root is None:
        return 0
    params, config, step = checkpoint_params(args.checkpoint)
    rows = []
    for noisy_name, clean_name in PAIRS.items():
        noisy = io.load_mesh(root / "synthetic/test/noisy" / f"{noisy_name}.obj")
        clean = io.load_mesh(root / "synthetic/test/original" / f"{clean_name}.obj")
        prepared = mesh.prepare(noisy)
        raw = pipeline.predict_normals(prepared, params, config)
        truth = mesh.face_normals_and_areas(np.asarray(clean.vertices), np.asarray(clean.faces))[0]
        # The docstring's 60 iterations and no refinement: the setting checkpoint.json was measured
        # with, whatever denoise's defaults have become since.
        denoised = pipeline.denoise(noisy, params, config, pipeline.DenoiseOptions(iterations=60, refinement="none"))
        common = {"mesh": clean_name, "faces": len(noisy.faces), "noisy_file": noisy_name, "step": step,
                  "checkpoint": str(args.checkpoint)}
        rows.append({"metric": "angular_error_noisy", "value": metrics.mean_angular_error(noisy, clean), "unit": "deg", **common})
        rows.append({"metric": "angular_error_raw_normals",
                     "value": float(metrics.angular_errors_of_normals(raw, truth).mean()), "unit": "deg", **common})
        rows.append({"metric": "angular_error_after_vertex_update",
                     "value": metrics.mean_angular_error(denoised, clean), "unit": "deg", **common})
        best = best_baseline(clean_name)
        if best:
            rows.append({"metric": "angular_error_best_tuned_baseline", "value": best[1], "unit": "deg",
                         "baseline": best[0], **common})
        for r in rows[-4:]:
            print(f"{clean_name:13s} {r['metric']:36s} {r['value']:6.2f} {r.get('baseline', '')}")
    print(f"wrote {write_results('checkpoint', rows)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
