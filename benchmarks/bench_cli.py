"""Whole-process figures of the command line: how fast it answers, and a batch's time per mesh.

Run from the repository root: ``python -m benchmarks.bench_cli``. Writes
``benchmarks/results/cli.json`` (or ``--name``). Every figure is the median of ``--runs`` runs
of a fresh ``python -m jaxdenoise`` process after one warm-up run (which fills the OS file
cache and JAX's compilation cache):

- ``help_wall``, ``version_wall``, ``refusal_wall``: ``--help``, ``--version`` and a refused
  output (``.dae``), which import no JAX.
- ``batch_per_mesh_warm``: ``jaxdenoise denoise IN OUT -v`` over a folder of ``--meshes`` noisy
  icospheres of one size with the bundled model; per run, the median over every file but the
  first of its load + denoise + write time, as ``-v`` prints it.
- ``batch_wall_per_mesh``: the same runs' whole-process wall time (JAX import, model load and
  the first file's compile included) divided by the number of meshes.
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.common import REPO, result_name, write_results

STAGES = re.compile(r"load ([\d.]+) s, denoise ([\d.]+) s, write ([\d.]+) s")
NOTE = "whole process, fresh interpreter each run; other work ran beside it on this shared 2-core machine"


def _wall(argv: list[str], **kwargs) -> tuple[float, subprocess.CompletedProcess]:
    env = dict(os.environ, PYTHONPATH=str(REPO))
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "jaxdenoise", *argv], capture_output=True, text=True, env=env, **kwargs)
    return time.perf_counter() - start, done


def _median_wall(argv: list[str], runs: int, expect: int) -> list[float]:
    times = []
    for i in range(runs + 1):
        seconds, done = _wall(argv)
        if done.returncode != expect:
            raise SystemExit(f"jaxdenoise {' '.join(argv)} exited {done.returncode}: {done.stderr.strip()[-300:]}")
        if i:  # the first run warms the file cache
            times.append(seconds)
    return times


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=5, help="measured runs per figure (default: %(default)s)")
    parser.add_argument("--meshes", type=int, default=20, help="meshes in the batch folder (default: %(default)s)")
    parser.add_argument("--subdivisions", type=int, default=4, choices=range(1, 6),
                        help="icosphere subdivisions of each mesh: 20 * 4**k faces (default: %(default)s)")
    parser.add_argument("--name", type=result_name, default="cli", help="results file stem (default: %(default)s)")
    args = parser.parse_args(argv)
    if args.runs < 1 or args.meshes < 2:
        parser.error("--runs must be at least 1 and --meshes at least 2")

    import numpy as np
    import trimesh

    from jaxdenoise import io

    rows = []

    def row(metric, times, unit="s", faces=None, **extra):
        value = statistics.median(times)
        rows.append({"metric": metric, "value": round(value, 4), "unit": unit, "mesh": extra.pop("mesh", None),
                     "faces": faces, "runs": [round(t, 4) for t in times], "note": NOTE, **extra})
        print(f"{metric:24s} {value:8.3f} {unit}  (runs: {', '.join(f'{t:.3f}' for t in times)})", flush=True)

    with tempfile.TemporaryDirectory() as scratch:
        scratch = Path(scratch)
        sphere = trimesh.creation.icosphere(args.subdivisions)
        (scratch / "in").mkdir()
        edge = float(np.linalg.norm(sphere.vertices[sphere.edges[:, 0]] - sphere.vertices[sphere.edges[:, 1]], axis=1).mean())
        for k in range(args.meshes):
            noise = np.random.default_rng(k).normal(size=sphere.vertices.shape) * 0.2 * edge
            io.save_mesh(trimesh.Trimesh(sphere.vertices + noise, sphere.faces, process=False), scratch / "in" / f"m{k:02d}.obj")
        io.save_mesh(sphere, scratch / "one.obj")

        row("help_wall", _median_wall(["--help"], args.runs, 0))
        row("version_wall", _median_wall(["--version"], args.runs, 0))
        row("refusal_wall", _median_wall(["denoise", str(scratch / "one.obj"), str(scratch / "out.dae")], args.runs, 2))

        per_mesh, wall_per_mesh = [], []
        faces = len(sphere.faces)
        for i in range(args.runs + 1):
            out = scratch / f"out{i}"
            seconds, done = _wall(["denoise", str(scratch / "in"), str(out), "-v"])
            if done.returncode != 0:
                raise SystemExit(f"the batch exited {done.returncode}: {done.stderr.strip()[-300:]}")
            stages = [sum(map(float, m.groups())) for m in STAGES.finditer(done.stderr)]
            if len(stages) != args.meshes:
                raise SystemExit(f"expected {args.meshes} stage lines from -v, found {len(stages)}")
            if i:
                per_mesh.append(statistics.median(stages[1:]))
                wall_per_mesh.append(seconds / args.meshes)
        batch = {"meshes": args.meshes, "mesh": f"noisy icosphere({args.subdivisions}), bundled model, defaults"}
        row("batch_per_mesh_warm", per_mesh, faces=faces, **batch)
        row("batch_wall_per_mesh", wall_per_mesh, faces=faces, **batch)

    path = write_results(args.name, rows)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
