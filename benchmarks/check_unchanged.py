"""Does ``denoise`` with its defaults still give the same vertices? A check for speed work.

Saves the vertices ``denoise`` (bundled model, default options) gives on a few shared meshes
(fresh n2 noise on test originals, the real noisy test pairs, and the 168k-face scan, which goes
through patches), or compares a new run against such a file and prints the worst relative
difference (max |a - b| / max |a|, per mesh).

    python -m benchmarks.check_unchanged save /tmp/before.npz
    python -m benchmarks.check_unchanged compare /tmp/before.npz     # exit 1 above --tolerance
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

FRESH = ["sharp_sphere", "joint", "part_Lp", "carter100K"]
SCAN = "scans/iron.ply"


def cases(root):
    """``(label, noisy mesh)`` for every case, loaded lazily."""
    from jaxdenoise.datasets import CNRDataset
    from jaxdenoise.io import load_mesh

    test = CNRDataset(root / "synthetic", "test")
    for pair in test.fresh_pairs("n2", seed=2001, draws=1, names=FRESH):
        yield f"fresh_{pair.name}_n2", pair.noisy
    for pair in test:
        yield f"real_{pair.name}_{pair.level}", pair.noisy
    yield "scan_iron", load_mesh(root / SCAN)


def denoised_vertices(root) -> dict[str, np.ndarray]:
    from jaxdenoise.pipeline import denoise

    out = {}
    for label, noisy in cases(root):
        out[label] = np.asarray(denoise(noisy).vertices, dtype=np.float64)
        print(f"{label}: {len(noisy.faces)} faces", flush=True)
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("action", choices=("save", "compare"))
    parser.add_argument("path", help="the .npz file of reference vertices")
    parser.add_argument("--tolerance", type=float, default=1e-5, help="largest relative difference (default 1e-5)")
    args = parser.parse_args(argv)
    from benchmarks.common import meshes_or_say_why

    root = meshes_or_say_why()
    if root is None:
        return 0
    vertices = denoised_vertices(root)
    if args.action == "save":
        np.savez(args.path, **vertices)
        print(f"wrote {args.path}")
        return 0
    before = np.load(args.path)
    worst = 0.0
    for label, after in vertices.items():
        reference = before[label]
        relative = float(np.abs(after - reference).max() / np.abs(reference).max())
        worst = max(worst, relative)
        print(f"{label:<28} max relative difference {relative:.2e}")
    print(f"worst {worst:.2e} (tolerance {args.tolerance:.0e})")
    return 0 if worst <= args.tolerance else 1


if __name__ == "__main__":
    sys.exit(main())
