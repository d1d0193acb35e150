"""Speed and memory of the core pipeline on real meshes (issue 2's targets).

For each mesh: preprocessing (prepare + facet graph + Graclus hierarchy + features + padding),
the network forward pass (random weights), 60 vertex-update iterations, the bilateral refinement
after the update and the two settings of the adaptive one that ``denoise`` runs by default (and
its flat share), each as the median of warm runs, plus cold compile times; and the peak resident
memory of a whole ``denoise`` call, measured in a fresh process per mesh so that earlier meshes
do not inflate it. Then what a user of the bundled model waits for: ``jaxdenoise --help``, a
whole ``jaxdenoise denoise IN OUT`` process with a warm compilation cache (the first of six runs
fills a fresh cache folder, the median of the other five is the row), that process's import,
mesh loading and first ``denoise`` call timed apart (a child with the same cache), and ``denoise``
with its defaults in a warm process, each stage of it timed apart.

    python -m benchmarks.bench_core            # writes benchmarks/results/core.json
    python -m benchmarks.bench_core --quick    # one repeat, the two smaller meshes
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import jax
import numpy as np
import trimesh

from benchmarks.common import REPO, median_seconds, meshes_or_say_why, result_name, timed, write_results
from jaxdenoise import graph, mesh, refinement, unet, vertex_update, weights
from jaxdenoise.features import network_inputs
from jaxdenoise.pipeline import DenoiseOptions, apply_network, denoise, enable_compilation_cache

MESHES = {
    "sharp_sphere": "synthetic/test/original/sharp_sphere.obj",
    "carter100K": "synthetic/test/original/carter100K.obj",
    "iron": "scans/iron.ply",
}


SMALL_PATCHES = 20_000

# The meshes of the whole-process rows (the 21k and 100k faces).
PROCESS_MESHES = ("sharp_sphere", "carter100K")


def load(path) -> trimesh.Trimesh:
    return trimesh.load(path, process=False, force="mesh")


def preprocess(m: trimesh.Trimesh):
    prepared = mesh.prepare(m)
    return prepared, network_inputs(prepared.vertices, prepared.faces)


def bench_mesh(name: str, m: trimesh.Trimesh, repeats: int, params, config) -> list[dict]:
    n = len(m.faces)
    rows = []

    def row(metric, value, unit, **extra):
        rows.append({"metric": metric, "value": float(value), "unit": unit, "mesh": name, "faces": n, **extra})

    t_pre, _ = median_seconds(lambda: preprocess(m), repeats=repeats)
    row("preprocessing", t_pre, "s", what="prepare + facet graph + hierarchy + features + padding")
    prepared, inputs = preprocess(m)
    for level, g in enumerate(inputs.hierarchy.graphs):
        row(f"level{level}_nodes", int(g.node_mask.sum()), "nodes", padded=int(g.node_mask.shape[0]))
        row(f"level{level}_table_width", g.neighbours.shape[1], "slots")
    device_h = graph.to_device(inputs.hierarchy)
    features = inputs.features

    forward = lambda: apply_network(params, features, device_h, config).block_until_ready()
    t_cold, _ = timed(forward)
    t_fwd, _ = median_seconds(forward, repeats=repeats)
    row("forward_first_call", t_cold, "s", what="compile (or persistent-cache load) + one run")
    row("forward", t_fwd, "s")

    normals = np.empty((n, 3))
    normals[inputs.order] = np.asarray(apply_network(params, features, device_h, config))[:n]
    update = lambda: vertex_update.update_vertices(prepared.vertices, prepared.faces, normals, iterations=60)
    t_cold_vu, _ = timed(update)
    t_vu, _ = median_seconds(update, repeats=repeats)
    row("vertex_update_first_call", t_cold_vu, "s", iterations=60)
    row("vertex_update", t_vu, "s", iterations=60)

    # The step after the update: the bilateral setting (one pass: graph, weights; 15 more
    # iterations), and the adaptive refinement, denoise's default: its flat share, then one of
    # its two settings, each timed, since which one runs depends on the mesh.
    updated = update()
    refine = lambda: refinement.refine(updated, prepared.faces, **refinement.REFINEMENT)
    t_refine, _ = median_seconds(refine, repeats=repeats)
    row("refinement", t_refine, "s", **refinement.REFINEMENT)
    t_share, _ = median_seconds(lambda: refinement.flat_share(updated, prepared.faces), repeats=repeats)
    row("refinement_flat_share", t_share, "s")
    for side in ("flat", "general"):
        setting = refinement.ADAPTIVE[side]
        t_side, _ = median_seconds(lambda: refinement.refine(updated, prepared.faces, **setting), repeats=repeats)
        row(f"refinement_adaptive_{side}", t_side, "s", **setting)
    return rows


def peak_memory_of_denoise(path: str, patch_faces: int) -> dict:
    """Runs ``denoise`` with the bundled default twice in a fresh process (with no disk cache, so
    the first run compiles); returns both times, the process's peak RSS and the route the mesh's
    noise reading took (:mod:`jaxdenoise.routing`: one network or two)."""
    code = (
        "import json, resource, time, trimesh\n"
        "from jaxdenoise.pipeline import DenoiseOptions, denoise, route_taken\n"
        f"m = trimesh.load({path!r}, process=False, force='mesh')\n"
        f"options = DenoiseOptions(patch_faces={patch_faces})\n"
        "t = time.perf_counter(); denoise(m, options=options); cold = time.perf_counter() - t\n"
        "t = time.perf_counter(); denoise(m, options=options); warm = time.perf_counter() - t\n"
        "route = route_taken(m).name\n"
        "print(json.dumps({'cold': cold, 'warm': warm, 'route': route,"
        " 'peak_rss_gib': resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20}))\n"
    )
    env = {**os.environ, "JAXDENOISE_CACHE": "off"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env)
    return json.loads(out.stdout.strip().splitlines()[-1])


def child_env(cache: str) -> dict:
    """The environment of a child process: this checkout's code, the given compilation cache."""
    path = os.environ.get("PYTHONPATH")
    return {**os.environ, "JAXDENOISE_CACHE": cache, "PYTHONPATH": str(REPO) + (os.pathsep + path if path else "")}


def process_seconds(command: list[str], env: dict, repeats: int) -> float:
    """Median wall time of ``repeats`` runs of a whole process (after one run that is not timed,
    which fills the compilation cache)."""
    times = []
    for i in range(repeats + 1):
        start = time.perf_counter()
        subprocess.run(command, check=True, env=env, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        if i:
            times.append(time.perf_counter() - start)
    return statistics.median(times)


# A new process's own account of where its time goes, the bundled model and the caller's cache.
PHASES = (
    "import time; start = time.perf_counter()\n"
    "import json, sys\n"
    "from jaxdenoise import io, pipeline, weights\n"
    "t = time.perf_counter(); phases = {'import': t - start}\n"
    "m = io.load_mesh(sys.argv[1]); phases['load_mesh'] = time.perf_counter() - t\n"
    "t = time.perf_counter(); pipeline.denoise(m); phases['first_denoise'] = time.perf_counter() - t\n"
    "t = time.perf_counter(); pipeline.denoise(m); phases['second_denoise'] = time.perf_counter() - t\n"
    "print(json.dumps(phases))\n"
)


def process_phases(path: str, env: dict, repeats: int) -> dict:
    """Medians over ``repeats`` processes of :data:`PHASES` (the cache already warm)."""
    runs = []
    for _ in range(repeats):
        out = subprocess.run([sys.executable, "-c", PHASES, path], check=True, env=env, cwd=REPO,
                             capture_output=True, text=True)
        runs.append(json.loads(out.stdout.strip().splitlines()[-1]))
    return {key: statistics.median(run[key] for run in runs) for key in runs[0]}


def denoise_stages(m: trimesh.Trimesh, params, config) -> dict:
    """Wall time of each stage of a ``denoise`` call with the default options, run by hand in
    the order ``denoise`` runs them (one patch: the mesh must fit ``patch_faces``)."""
    options = DenoiseOptions()
    out = {}
    start = time.perf_counter()
    prepared = mesh.prepare(m)
    out["prepare"] = (t := time.perf_counter()) - start
    inputs = network_inputs(prepared.vertices, prepared.faces, options.graph_kind, options.seed)
    out["network_inputs"] = (t2 := time.perf_counter()) - t
    predicted = np.asarray(apply_network(params, inputs.features, graph.to_device(inputs.hierarchy), config))
    out["network"] = (t := time.perf_counter()) - t2
    normals = np.empty((prepared.n_faces, 3))
    normals[inputs.order] = predicted[: prepared.n_faces]
    updated = vertex_update.update_vertices(prepared.vertices, prepared.faces, normals, iterations=options.iterations)
    out["vertex_update"] = (t2 := time.perf_counter()) - t
    setting = refinement.adaptive_setting(updated, prepared.faces)
    out["refinement_flat_share"] = (t := time.perf_counter()) - t2
    refined = refinement.refine(updated, prepared.faces, **setting)
    out["refinement_filter_and_update"] = (t2 := time.perf_counter()) - t
    prepared.to_trimesh(refined, np.asarray(m.faces))
    out["to_trimesh"] = time.perf_counter() - t2
    return out


def user_rows(root: Path, names: list[str], repeats: int) -> list[dict]:
    """The whole-process and bundled-model rows (see the module docstring)."""
    rows = []
    params, config = weights.load()
    enable_compilation_cache()
    env_help = child_env("off")
    t_help = process_seconds([sys.executable, "-m", "jaxdenoise", "--help"], env_help, repeats)
    rows.append({"metric": "help_process", "value": t_help, "unit": "s", "mesh": None, "faces": None,
                 "what": "python -m jaxdenoise --help, whole process"})
    for name in names:
        path = root / MESHES[name]
        m = load(path)
        n = len(m.faces)

        def row(metric, value, unit="s", **extra):
            rows.append({"metric": metric, "value": float(value), "unit": unit, "mesh": name, "faces": n,
                         "model": "bundled", **extra})

        t_warm, _ = median_seconds(lambda: denoise(m), repeats=repeats)
        row("denoise_warm_bundled", t_warm, what="denoise(mesh) with its defaults in a warm process")
        if n <= DenoiseOptions().patch_faces:
            stages = [denoise_stages(m, params, config) for _ in range(repeats + 1)][1:]
            for key in stages[0]:
                row(f"denoise_stage_{key}", statistics.median(s[key] for s in stages))
        if name not in PROCESS_MESHES:
            continue
        with tempfile.TemporaryDirectory(prefix="jaxdenoise-bench-") as folder:
            env = child_env(str(Path(folder) / "cache"))
            out = str(Path(folder) / f"out{path.suffix}")
            command = [sys.executable, "-m", "jaxdenoise", "denoise", str(path), out]
            row("denoise_process_warm_cache", process_seconds(command, env, repeats),
                what="jaxdenoise denoise IN OUT, whole process, compilation cache warm")
            for key, value in process_phases(str(path), env, repeats).items():
                row(f"process_{key}", value, what="in a new process, compilation cache warm")
        print(f"  {name}: " + ", ".join(f"{r['metric']} {r['value']:.3f}" for r in rows if r["mesh"] == name), flush=True)
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="one repeat, the two smaller meshes")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--name", type=result_name, default="core", help="results file name (default: core)")
    args = parser.parse_args(argv)
    root = meshes_or_say_why()
    if root is None:
        return 0
    repeats = 1 if args.quick else args.repeats
    names = list(MESHES)[:2] if args.quick else list(MESHES)
    config = unet.UNetConfig()
    params = unet.init_params(jax.random.key(0), config)
    rows = []
    for name in names:
        m = load(root / MESHES[name])
        print(f"{name}: {len(m.faces)} faces", flush=True)
        rows += bench_mesh(name, m, repeats, params, config)
        # The default options, and small patches (bounded memory whatever the mesh size).
        for patch_faces in (DenoiseOptions().patch_faces, SMALL_PATCHES):
            whole = peak_memory_of_denoise(str(root / MESHES[name]), patch_faces)
            for key, metric, unit in (
                ("cold", "denoise_cold_process", "s"),
                ("warm", "denoise_warm", "s"),
                ("peak_rss_gib", "denoise_peak_rss", "GiB"),
            ):
                rows.append({"metric": metric, "value": whole[key], "unit": unit, "mesh": name,
                             "faces": len(m.faces), "patch_faces": patch_faces, "route": whole["route"]})
        for r in rows:
            if r["mesh"] == name:
                print(f"  {r['metric']:<26} {r['value']:10.3f} {r['unit']}  {r.get('patch_faces', '')}")
    rows += user_rows(root, names, repeats)
    path = write_results(args.name, rows, {"repeats": repeats, "options": dataclasses.asdict(DenoiseOptions())})
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
