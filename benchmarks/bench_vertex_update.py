"""Times vertex updating (60 iterations of paper eq. 6) and patch construction on real meshes.

Run from the repository root: ``python -m benchmarks.bench_vertex_update``. Writes
``benchmarks/results/vertex_update.json``. Each mesh is loaded with ``trimesh.load(path,
process=False, force='mesh')`` and :func:`jaxdenoise.mesh.prepare`, and is updated with its own
face normals (the work per iteration does not depend on the normals' values).
"""

from __future__ import annotations

import argparse
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np
import trimesh

from benchmarks.common import median_seconds, meshes_dir, write_results
from jaxdenoise import graph, mesh, patches, vertex_update
from jaxdenoise.facet_graph import facet_graph

MESHES = [
    "synthetic/test/noisy/sharp_sphere_n3.obj",
    "synthetic/test/original/carter100K.obj",
    "scans/iron.ply",
]
ITERATIONS = 60
REPEATS = 7


def main(argv=None) -> int:
    argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter).parse_args(argv)
    root = meshes_dir()
    if root is None:
        print("reference meshes not found (set JAXDENOISE_MESHES or place ../shared/meshes)")
        return 1
    rows = []

    def row(metric, value, unit, name, faces, **extra):
        rows.append({"metric": metric, "value": round(float(value), 4), "unit": unit, "mesh": name, "faces": faces, **extra})
        print(f"{name:40s} {faces:7d} {metric:32s} {value:9.4f} {unit}", flush=True)

    for relative in MESHES:
        path = root / relative
        prepared = mesh.prepare(trimesh.load(path, process=False, force="mesh"))
        vertices, faces = prepared.vertices, prepared.faces
        normals, _ = mesh.face_normals_and_areas(vertices, faces)
        n_face = int(faces.shape[0])
        name = relative

        # The numpy convenience wrapper: padding, transfer, cached jit, copy back. Its first call
        # is cold (it compiles), so it runs before anything else compiles the same program.
        update = lambda: vertex_update.update_vertices(vertices, faces, normals, iterations=ITERATIONS)
        start = time.perf_counter()
        update()
        row("update_vertices_first_call", time.perf_counter() - start, "s", name, n_face, iterations=ITERATIONS)
        wrapped, times = median_seconds(update, repeats=REPEATS)
        row("update_vertices", wrapped, "s", name, n_face, iterations=ITERATIONS, min=min(times))

        # The jitted program alone, on device arrays (what a caller inside a pipeline pays).
        padded_vertices, padded_faces, mask = vertex_update.pad_mesh(vertices, faces)
        args = (
            jnp.asarray(padded_vertices, dtype=jnp.float32),
            jnp.asarray(padded_faces),
            jnp.asarray(graph.pad_rows(normals, padded_faces.shape[0]), dtype=jnp.float32),
            jnp.asarray(mask),
        )
        # A fresh function, so that lowering and compiling miss the caches the wrapper filled.
        fn = jax.jit(lambda *a: vertex_update.update_vertices_padded(*a, iterations=ITERATIONS))
        start = time.perf_counter()
        compiled = fn.lower(*args).compile()
        row("compile", time.perf_counter() - start, "s", name, n_face, iterations=ITERATIONS)
        jitted, times = median_seconds(lambda: jax.block_until_ready(compiled(*args)), repeats=REPEATS)
        row("update_jitted", jitted, "s", name, n_face, iterations=ITERATIONS, min=min(times))
        # Process CPU time (all threads) of the same call: less sensitive to other load on the
        # machine than wall time; close to wall time where XLA runs the loop on one thread.
        cpu = []
        for _ in range(REPEATS):
            start = time.process_time()
            jax.block_until_ready(compiled(*args))
            cpu.append(time.process_time() - start)
        row("update_jitted_cpu_time", float(np.median(cpu)), "s", name, n_face, iterations=ITERATIONS)

        # Backward pass through the update (paper 6.4), with rematerialisation.
        loss = lambda x, f, n, m: jnp.sum(vertex_update.update_vertices_padded(x, f, n, m, ITERATIONS, remat=True) ** 2)
        grad = jax.jit(jax.grad(loss, argnums=(0, 2)))
        start = time.perf_counter()
        jax.block_until_ready(grad(*args))
        row("grad_remat_first_call", time.perf_counter() - start, "s", name, n_face, iterations=ITERATIONS)
        backward, _ = median_seconds(lambda: jax.block_until_ready(grad(*args)), repeats=3)
        row("grad_remat", backward, "s", name, n_face, iterations=ITERATIONS)

        if relative == "scans/iron.ply":
            g = facet_graph(faces)
            for max_faces, halo in [(20000, 6), (100000, 10)]:
                elapsed, built = median_seconds(lambda: patches.make_patches(g, max_faces, halo), repeats=3, warmup=0)
                built = patches.make_patches(g, max_faces, halo)
                sizes = [p.face_ids.size for p in built]
                row(
                    "make_patches", elapsed, "s", name, n_face, max_faces=max_faces, halo_rings=halo,
                    patches=len(built), largest=max(sizes), faces_in_patches_over_faces=round(sum(sizes) / n_face, 3),
                )
            rng = np.random.default_rng(0)
            elapsed, _ = median_seconds(lambda: patches.training_patch(g, 20000, rng), repeats=5)
            row("training_patch", elapsed, "s", name, n_face, n_faces=20000)

    path = write_results("vertex_update", rows)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
