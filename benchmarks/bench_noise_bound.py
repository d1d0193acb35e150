"""How large the do-no-harm bound must be to leave noisy meshes alone (on training meshes).

    python -m benchmarks.bench_noise_bound [--train-meshes a,b] [--name NAME]

For a few ``synthetic/train`` originals at n1 and n3 (one fresh draw each): ``denoise`` without
the bound, then the displacement of each vertex over the input's estimated noise
(``noise_level.noise_sigma``; its quantiles), and the mean angular error against the original
after bounding the same result at several multiples of that estimate. The smallest multiple that
leaves every case's error unchanged is ``options.NOISE_BOUND``'s reason.

Writes ``benchmarks/results/noise_bound.json`` (``NAME.json``).
"""

from __future__ import annotations

import argparse

import numpy as np

from benchmarks.common import meshes_or_say_why, result_name, write_results
from jaxdenoise import metrics, noise_level, pipeline
from jaxdenoise.datasets import CNRDataset

BOUNDS = (2.0, 3.0, 4.0, 6.0)
SEED = 7  # not a test seed: these are training meshes


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--train-meshes", default="broken_bullet,max_planck,airplane",
                        help="comma-separated synthetic/train originals (default: %(default)s)")
    parser.add_argument("--name", type=result_name, default="noise_bound", help="benchmarks/results/NAME.json")
    args = parser.parse_args(argv)
    root = meshes_or_say_why()
    if root is None:
        return 0
    pipeline.enable_compilation_cache()
    train = CNRDataset(root / "synthetic", "train")
    rows = []
    for name in args.train_meshes.split(","):
        for level in ("n1", "n3"):
            pair = next(iter(train.fresh_pairs(level, seed=SEED, names=[name])))
            given, faces = np.asarray(pair.noisy.vertices), np.asarray(pair.noisy.faces)
            common = {"mesh": name, "faces": len(faces), "level": level}
            result = pipeline.denoise(pair.noisy, options=pipeline.DenoiseOptions(noise_bound=None))
            moved = np.asarray(result.vertices)
            ratio = np.linalg.norm(moved - given, axis=1) / noise_level.noise_sigma(given, faces)
            for q in (50, 90, 99, 99.9, 100):
                rows.append({"metric": f"displacement_over_sigma_p{q}", "value": float(np.percentile(ratio, q)),
                             "unit": "sigma", **common})
            unbounded = metrics.mean_angular_error(result, pair.original)
            rows.append({"metric": "angular_error", "value": unbounded, "unit": "deg", **common, "bound": None})
            line = f"{name:14s} {level}  p99.9 {np.percentile(ratio, 99.9):.2f} sigma  unbounded {unbounded:.3f}"
            for bound in BOUNDS:
                error = metrics.mean_angular_error((noise_level.bound_displacement(given, faces, moved, bound), faces),
                                                   pair.original)
                rows.append({"metric": "angular_error", "value": error, "unit": "deg", **common, "bound": bound,
                             "change": error - unbounded})
                line += f"  {bound:g}: {error:.3f}"
            print(line, flush=True)
    path = write_results(args.name, rows, {"bounds": list(BOUNDS), "seed": SEED})
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
