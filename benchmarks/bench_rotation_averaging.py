"""How many rotations of the frame to average over (``DenoiseOptions.frame_rotations``): error
and time against the count, on meshes the model was not trained on and the test set never sees.

    python -m benchmarks.bench_rotation_averaging [--model PATH] [--counts 1,2,4,8,16]

The network's normals depend a little on the orientation of the frame it works in: it learns
rotation invariance from data, and for near-symmetric shapes (a sphere) the principal-axis frame
is arbitrary anyway. Averaging the unit normals over several rotations of the frame cancels part
of that error, at the cost of one network pass per rotation. The count is chosen here, on the
training meshes the bundled lineage held back for validation (``bench_generalisation``'s split:
3 meshes, seed 0), with one fresh noise draw per level that no other benchmark uses, so the test
set's scores do not choose it.

Per mesh, level and count: the mean angular error of the raw normals and after 60 vertex-update
iterations. Per count: the warm time of a whole ``denoise`` call on the largest of the meshes
(median of 3), and its ratio to one rotation, measured in the same run.

Writes ``benchmarks/results/rotation_averaging.json``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from benchmarks.bench_generalisation import split_names
from benchmarks.bench_quality import LEVELS, load_any, model_sha256
from benchmarks.common import meshes_or_say_why, result_name, write_results
from jaxdenoise import mesh, metrics, pipeline, vertex_update
from jaxdenoise.datasets import CNRDataset, fresh_pairs

SEED = 5000  # noise seeds 5000 + level index: draws no other benchmark uses
TIMING_RUNS = 3


def counts_argument(text: str) -> list[int]:
    try:
        counts = [int(c) for c in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"counts must be whole numbers >= 1, got {text!r}") from None
    if not counts or min(counts) < 1:
        raise argparse.ArgumentTypeError(f"counts must be whole numbers >= 1, got {text!r}")
    return counts


def errors_by_count(params, config, noisy, original, counts: list[int]) -> dict[int, tuple[float, float]]:
    """``{count: (raw normals error, error after the vertex update)}`` in degrees; the mesh is
    prepared once, the network run for each count."""
    prepared = mesh.prepare(noisy)
    truth = mesh.face_normals_and_areas(np.asarray(original.vertices), np.asarray(original.faces))[0]
    out = {}
    for count in counts:
        options = pipeline.DenoiseOptions(frame_rotations=count)
        normals = pipeline.predict_normals(prepared, params, config, options)
        vertices = vertex_update.update_vertices(prepared.vertices, prepared.faces, normals, iterations=options.iterations)
        result = prepared.to_trimesh(vertices, np.asarray(noisy.faces))
        out[count] = (float(metrics.angular_errors_of_normals(normals, truth).mean()),
                      metrics.mean_angular_error(result, original))
    return out


def warm_seconds(params, config, noisy, count: int) -> float:
    """Median wall time of ``denoise`` with ``count`` rotations, after one untimed call."""
    options = pipeline.DenoiseOptions(frame_rotations=count)
    pipeline.denoise(noisy, params, config, options)
    times = []
    for _ in range(TIMING_RUNS):
        start = time.perf_counter()
        pipeline.denoise(noisy, params, config, options)
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", type=Path, help="a model file or checkpoint (default: the bundled model)")
    parser.add_argument("--counts", type=counts_argument, default=[1, 2, 4, 8, 16])
    parser.add_argument("--name", type=result_name, default="rotation_averaging")
    args = parser.parse_args(argv)
    root = meshes_or_say_why()
    if root is None:
        return 0
    pipeline.enable_compilation_cache()
    params, config, described = load_any(args.model)
    about = {"model": described, "sha256": model_sha256(args.model)}
    names = split_names(root, 3, 0)["validation"]
    dataset = CNRDataset(root / "synthetic", "train")
    rows, sums = [], {c: np.zeros(2) for c in args.counts}
    largest = None
    for name in names:
        original = dataset.load_original(name)
        for level in LEVELS:
            noisy = fresh_pairs([(name, original)], level, seed=SEED + LEVELS.index(level), draws=1)[0].noisy
            if largest is None or len(noisy.faces) > len(largest[2].faces):
                largest = (name, level, noisy)
            for count, (raw, after) in errors_by_count(params, config, noisy, original, args.counts).items():
                sums[count] += (raw, after)
                common = {"mesh": name, "faces": len(original.faces), "level": level, "frame_rotations": count, **about}
                rows += [{"metric": "angular_error_raw_normals", "value": raw, "unit": "deg", **common},
                         {"metric": "angular_error", "value": after, "unit": "deg", **common}]
                print(f"{name:10s} {level} rotations {count:3d}  raw {raw:5.2f}  after VU {after:5.2f} deg", flush=True)
    cases = len(names) * len(LEVELS)
    for count in args.counts:
        raw, after = sums[count] / cases
        common = {"mesh": "validation", "faces": None, "level": "all", "frame_rotations": count, "cases": cases, **about}
        rows += [{"metric": "angular_error_raw_normals_mean", "value": float(raw), "unit": "deg", **common},
                 {"metric": "angular_error_mean", "value": float(after), "unit": "deg", **common}]
    name, level, noisy = largest
    seconds = {count: warm_seconds(params, config, noisy, count) for count in args.counts}
    for count, value in seconds.items():
        common = {"mesh": name, "faces": len(noisy.faces), "level": level, "frame_rotations": count, **about}
        rows += [{"metric": "denoise_seconds_warm", "value": value, "unit": "s", "runs": TIMING_RUNS, **common},
                 {"metric": "denoise_seconds_ratio_to_one_rotation", "value": value / seconds[args.counts[0]],
                  "unit": "1", "baseline_rotations": args.counts[0], **common}]
        print(f"rotations {count:3d}: denoise {value:.2f} s on {name} ({len(noisy.faces)} faces)", flush=True)
    path = write_results(args.name, rows, {"counts": args.counts, "validation_meshes": names})
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
