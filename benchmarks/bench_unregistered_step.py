"""Time and peak memory of one gradient of the unregistered loss (paper 6.4) on a ~20k-face mesh.

Run from the repository root: ``python -m benchmarks.bench_unregistered_step``. Writes
``benchmarks/results/unregistered_step.json``.

The step is ``value_and_grad`` with respect to the network's parameters of
:func:`jaxdenoise.chamfer.unregistered_loss`: U-Net normals -> 60 iterations of vertex updating
(eq. 6) -> Chamfer loss against the clean vertices (500 samples per side). The mesh is rockerarm
of the synthetic training set (20,088 faces), prepared, with "n2" noise
(:func:`jaxdenoise.noise.add_noise`); the clean mesh is the target. Each variant runs in a fresh
subprocess, so that ``ru_maxrss`` is its own peak:

* ``remat``: the vertex-update steps are recomputed in the backward pass (``jax.checkpoint``);
* ``no_remat``: every step's intermediates are stored;
* ``implicit``: the vertex update replaced by the proximal solve of eq. 5, differentiated
  implicitly with jaxopt (:mod:`jaxdenoise.implicit_update`): no per-iteration storage;
* ``network_only``: the same network gradient under a plain loss on the normals, the reference
  for what the vertex update and the Chamfer loss add.

Each variant also reports ``update_error_clean_normals``: the mean distance (bounding-box
diagonals) from the updated vertices to the clean ones when the update is given the clean
normals, i.e. how well that vertex update itself restores the mesh.

The issue's bar: a training step on a 20k-face patch fits in 8 GB.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

MESH = "synthetic/train/original/rockerarm.obj"
VARIANTS = ("remat", "no_remat", "implicit", "network_only")
REPEATS = 3


def child(variant: str) -> dict:
    import jax
    import jax.numpy as jnp
    import numpy as np
    import trimesh

    from benchmarks.common import median_seconds, meshes_dir, peak_rss_gib
    from jaxdenoise import chamfer, graph, implicit_update, mesh, noise, unet, vertex_update
    from jaxdenoise.features import network_inputs

    prepared = mesh.prepare(trimesh.load(meshes_dir() / MESH, process=False, force="mesh"))
    clean, faces = prepared.vertices, prepared.faces
    noisy = np.asarray(noise.add_noise((clean, faces), "n2", seed=0).vertices)
    inputs = network_inputs(noisy, faces)
    n_face_pad = inputs.features.shape[0]
    vertices, padded_faces, face_mask = vertex_update.pad_mesh(noisy, faces[inputs.order], n_face_pad=n_face_pad)
    target = graph.pad_rows(clean, vertices.shape[0])
    target_mask = np.arange(vertices.shape[0]) < clean.shape[0]
    clean_normals = graph.pad_rows(mesh.face_normals_and_areas(clean, faces[inputs.order])[0], n_face_pad)

    config = unet.UNetConfig()
    params = unet.init_params(jax.random.PRNGKey(0), config)
    f32 = lambda a: jnp.asarray(a, dtype=jnp.float32)  # noqa: E731
    features, hierarchy = f32(inputs.features), graph.to_device(inputs.hierarchy)
    mesh_args = (f32(vertices), jnp.asarray(padded_faces), jnp.asarray(face_mask), f32(target), jnp.asarray(target_mask))
    clean_normals = f32(clean_normals)

    def loss(params, key):
        normals = unet.apply(params, features, hierarchy, config)
        if variant == "network_only":
            return -jnp.sum(normals * clean_normals) / clean.shape[0]
        if variant == "implicit":
            return chamfer.unregistered_loss(normals, *mesh_args, key=key, solver="implicit")
        return chamfer.unregistered_loss(normals, *mesh_args, key=key, iterations=60, remat=variant == "remat")

    if variant == "implicit":
        updated = implicit_update.implicit_update_padded(mesh_args[0], mesh_args[1], clean_normals, mesh_args[2])
    else:
        updated = vertex_update.update_vertices_padded(mesh_args[0], mesh_args[1], clean_normals, mesh_args[2], 60)
    n_real = clean.shape[0]
    # The noisy and clean vertices share their numbering (the mesh was noised in place).
    update_error = float(np.linalg.norm(np.asarray(updated)[:n_real] - clean, axis=1).mean())

    step = jax.jit(jax.value_and_grad(loss))
    key = jax.random.PRNGKey(1)
    rss_before = peak_rss_gib()
    start = time.perf_counter()
    value, grads = step(params, key)
    jax.block_until_ready(grads)
    first = time.perf_counter() - start
    warm, times = median_seconds(lambda: jax.block_until_ready(step(params, key)), repeats=REPEATS, warmup=0)
    finite = all(bool(jnp.isfinite(g).all()) for g in jax.tree_util.tree_leaves(grads))
    return {"variant": variant, "faces": int(faces.shape[0]), "vertices": int(clean.shape[0]), "face_pad": n_face_pad,
            "loss": float(value), "finite_grads": finite, "first_call_s": first, "step_s": warm, "step_min_s": min(times),
            "peak_rss_gib": peak_rss_gib(), "peak_rss_before_step_gib": rss_before,
            "update_error_clean_normals": update_error,
            "noisy_error": float(np.linalg.norm(noisy - clean, axis=1).mean())}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--child", choices=VARIANTS, help=argparse.SUPPRESS)  # one variant, in its own process
    args = parser.parse_args(argv)
    if args.child:
        print(json.dumps(child(args.child)))
        return 0
    from benchmarks.common import meshes_dir, write_results

    if meshes_dir() is None:
        print("reference meshes not found (set JAXDENOISE_MESHES or place ../shared/meshes)")
        return 1
    rows = []
    for variant in VARIANTS:
        done = subprocess.run([sys.executable, "-m", "benchmarks.bench_unregistered_step", "--child", variant],
                              capture_output=True, text=True, check=True)
        out = json.loads(done.stdout.strip().splitlines()[-1])
        print(out, flush=True)
        common = {"mesh": MESH, "faces": out["faces"], "method": variant,
                  "iterations": "cg (implicit)" if variant == "implicit" else 60,
                  "samples_per_side": 500, "vertices": out["vertices"]}
        for metric, unit in (("step_s", "s"), ("step_min_s", "s"), ("first_call_s", "s"),
                             ("peak_rss_gib", "GiB"), ("peak_rss_before_step_gib", "GiB"), ("loss", "diagonal"),
                             ("update_error_clean_normals", "diagonal"), ("noisy_error", "diagonal")):
            rows.append({"metric": metric, "value": out[metric], "unit": unit, **common,
                         "finite_grads": out["finite_grads"]})
    path = write_results("unregistered_step", rows, {"note": "each variant in a fresh subprocess; peak RSS is the "
                                                     "whole process (JAX runtime, mesh, compile included)"})
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
