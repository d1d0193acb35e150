"""Time and peak memory of ``denoise`` on a mesh of over a million faces (issue 24, "Scale").

A shared mesh (grayloc, 68.6k faces) subdivided with ``trimesh.remesh.subdivide`` until it passes
one million faces, made here and never saved in the repository (only in a temporary folder). The
denoise runs with the default options and the bundled model in a fresh child process, which
reports its own peak resident memory (``ru_maxrss``), so that building the mesh does not count.

    python -m benchmarks.bench_scale            # writes benchmarks/results/scale.json
    python -m benchmarks.bench_scale --faces 300000 --name scale_small   # a smaller check
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from benchmarks.common import meshes_or_say_why, result_name, write_results

SOURCE = "synthetic/test/original/grayloc.obj"
TARGET_FACES = 1_000_000
RSS_LIMIT_GIB = 4.0


def child(path: str) -> None:
    """Runs in the fresh process: loads the arrays, denoises, prints one JSON line."""
    import resource
    import time

    import trimesh

    import jaxdenoise

    data = np.load(path)
    m = trimesh.Trimesh(vertices=data["vertices"], faces=data["faces"], process=False)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
    start = time.perf_counter()
    out = jaxdenoise.denoise(m)
    seconds = time.perf_counter() - start
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
    moved = np.linalg.norm(np.asarray(out.vertices) - data["vertices"], axis=1)
    print(json.dumps({"seconds": seconds, "peak_rss_gib": peak, "rss_before_gib": before,
                      "finite": bool(np.isfinite(out.vertices).all()),
                      "same_faces": bool(np.array_equal(out.faces, data["faces"])),
                      "max_move_over_diag": float(moved.max() / np.linalg.norm(np.ptp(data["vertices"], axis=0)))}))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--faces", type=int, default=TARGET_FACES, help="subdivide until the mesh has more faces than this")
    parser.add_argument("--name", type=result_name, default="scale", help="results file stem")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(args.child)
        return
    root = meshes_or_say_why()
    if root is None:
        return
    import trimesh

    source = trimesh.load(root / SOURCE, process=False, force="mesh")
    vertices, faces = np.asarray(source.vertices), np.asarray(source.faces)
    steps = 0
    while len(faces) <= args.faces:
        vertices, faces = trimesh.remesh.subdivide(vertices, faces)
        steps += 1
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "mesh.npz"
        np.savez(path, vertices=vertices, faces=faces)
        done = subprocess.run([sys.executable, "-m", "benchmarks.bench_scale", "--child", str(path)],
                              capture_output=True, text=True, check=False)
    if done.returncode != 0:
        sys.exit(f"the denoise child failed (exit {done.returncode}):\n{done.stderr[-3000:]}")
    result = json.loads(done.stdout.strip().splitlines()[-1])
    name, n = f"grayloc subdivided x{steps}", len(faces)
    common = {"mesh": name, "faces": n, "vertices": len(vertices), "what": "denoise with the defaults, bundled model, fresh process (compiles included)"}
    rows = [
        {"metric": "denoise_time", "value": result["seconds"], "unit": "s", **common},
        {"metric": "peak_rss", "value": result["peak_rss_gib"], "unit": "GiB", "limit": RSS_LIMIT_GIB, **common},
        {"metric": "rss_before_denoise", "value": result["rss_before_gib"], "unit": "GiB", **common},
        {"metric": "max_move_over_diagonal", "value": result["max_move_over_diag"], "unit": "1", **common},
    ]
    print(json.dumps(result))
    print(write_results(args.name, rows, {"finite": result["finite"], "same_faces": result["same_faces"]}))


if __name__ == "__main__":
    main()
