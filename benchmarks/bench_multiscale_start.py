"""Where the multi-scale Chamfer variant starts, and where it ends, on the CPU-sized run's meshes.

    python -m benchmarks.bench_multiscale_start

The models are those of ``python -m experiments.unregistered --config unregistered_he`` and
``--config unregistered_residual`` (copied to ``experiments/checkpoints/unregistered_he/``). On
that run's test cases (its procedural test shapes and noise draws) each mesh is denoised by

- ``single_scale``: the standard model, then eq. 6 (60 iterations);
- ``multi_scale_pooled_start``: the standard model's normals with residual coarse heads at their
  initialisation, that is the normalised mean of the finer level's normals per cluster, then
  eq. 9-10 with (80, 20, 20) iterations: where the residual variant's Chamfer training starts;
- ``multi_scale_residual``: that network after its 600 Chamfer steps;
- ``multi_scale_direct``: the paper's multi-scale variant (fresh direct coarse heads) after its
  600 Chamfer steps.

With the clean mesh's own normals the multi-scale update ends close to the surface on these
meshes (``multiscale_pooled_clean_procedural.json``), so what separates these rows is the
normals. Writes ``benchmarks/results/multiscale_start.json``: vertex distance to the clean
surface over the bounding-box diagonal, and mean angular error.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

import jax

from benchmarks.bench_multiscale_pooled import procedural_cases
from benchmarks.common import REPO, write_results
from jaxdenoise import metrics, pipeline, train, unet, weights

MODELS = REPO / "experiments" / "checkpoints" / "unregistered_he"
MULTISCALE_ITERATIONS = (80, 20, 20)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.parse_args(argv)
    standard_path = MODELS / "standard.msgpack"
    standard, standard_network = weights.load_model(standard_path)
    start_network = dataclasses.replace(standard_network, multi_scale=True, coarse_heads="residual")
    # Exactly what the residual run starts from: the standard parameters, zero-output coarse heads.
    start = train.initial_params(standard_path, unet.init_params(jax.random.key(0), start_network))
    single = pipeline.DenoiseOptions(iterations=60, patch_faces=120_000, refinement="none")
    multi = dataclasses.replace(single, multiscale_iterations=MULTISCALE_ITERATIONS)
    methods = {
        "single_scale": (standard, standard_network, single),
        "multi_scale_pooled_start": (start, start_network, multi),
        "multi_scale_residual": (*weights.load_model(MODELS / "chamfer_multiscale_residual.msgpack"), multi),
        "multi_scale_direct": (*weights.load_model(MODELS / "chamfer_multiscale_direct.msgpack"), multi),
    }
    rows = []
    for name, level, noisy, original in procedural_cases():
        line = []
        for method, (params, network, options) in methods.items():
            result = pipeline.denoise(noisy, params, network, options)
            common = {"mesh": name, "faces": len(original.faces), "level": level, "method": method}
            distance = metrics.vertex_distance(result, original)
            angle = metrics.mean_angular_error(result, original)
            rows.append({"metric": "vertex_distance", "value": distance, "unit": "bbox_diagonal", **common})
            rows.append({"metric": "angular_error", "value": angle, "unit": "deg", **common})
            line.append(f"{method} {1e3 * distance:.2f}e-3 / {angle:.2f} deg")
        print(f"{name:16s} {level}  " + " | ".join(line), flush=True)
    print(f"wrote {write_results('multiscale_start', rows)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
