"""Speed and memory of the FeaSt U-Net on real meshes (random weights).

    python -m benchmarks.bench_network [--quick] [--layers]

Writes benchmarks/results/network.json. Rows: warm forward time per mesh (median of several
jitted runs), cold compile time with and without jax's persistent compilation cache, the train
step's backward (grad of the angular loss on 4,000 sampled faces) at ~20k faces, and peak RSS.
``--layers`` adds one row per convolution shape and layout at 100k faces: the measurement behind
``feast.pick_layout``. Skips (exit 0, no file) when the reference meshes are missing.
"""

from __future__ import annotations

import argparse
import tempfile
import time

import numpy as np

from benchmarks.common import median_seconds, meshes_or_say_why, peak_rss_gib, write_results

MESHES = {
    "rockerarm": "synthetic/train/original/rockerarm.obj",  # 20k faces: the training patch size
    "screwdriver": "synthetic/test/original/screwdriver.obj",  # 54k
    "carter100K": "synthetic/test/original/carter100K.obj",  # 100k
}
BACKWARD_MESH = "rockerarm"
N_SAMPLED = 4000


def timed(fn, repeats):
    """Median and all times of ``repeats`` runs (the caller has already warmed ``fn`` up)."""
    return median_seconds(fn, repeats, warmup=0)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="20k mesh only, 3 repeats")
    parser.add_argument("--layers", action="store_true", help="per-layer layout table at 100k faces")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    root = meshes_or_say_why()
    if root is None:
        return 0

    import jax

    # Persistent cache in a fresh folder: the first compile is cold, a later one in a new
    # process (simulated here by clearing jax's in-memory caches) loads from disk.
    cache_dir = tempfile.mkdtemp(prefix="jaxdenoise-cache-")
    jax.config.update("jax_compilation_cache_dir", cache_dir)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)

    import jax.numpy as jnp
    import trimesh

    from jaxdenoise import feast, mesh, unet
    from jaxdenoise.graph import to_device
    from jaxdenoise.features import network_inputs

    config = unet.UNetConfig()
    params = unet.init_params(jax.random.key(0), config)
    repeats = 3 if args.quick else args.repeats
    rows = []
    names = [BACKWARD_MESH] if args.quick else list(MESHES)

    def row(metric, value, unit, mesh, faces, **extra):
        rows.append({"metric": metric, "value": round(float(value), 4), "unit": unit, "mesh": mesh, "faces": faces, **extra})
        print(rows[-1], flush=True)

    forward = jax.jit(unet.apply, static_argnums=3)
    inputs = {}
    for name in names:
        path = root / MESHES[name]
        if not path.exists():
            print(f"{path} missing: skipped")
            continue
        prepared = mesh.prepare(trimesh.load(path, process=False, force="mesh"))
        prepared_inputs = network_inputs(prepared.vertices, prepared.faces)
        n_face = prepared.n_faces
        features, hierarchy = jnp.asarray(prepared_inputs.features), to_device(prepared_inputs.hierarchy)
        inputs[name] = (features, hierarchy, n_face)
        n_edges = [int(np.asarray(g.receivers < g.node_mask.shape[0] - 1).sum()) for g in hierarchy.graphs]
        shape = {
            "nodes_padded": [int(g.node_mask.shape[0]) for g in hierarchy.graphs],
            "edges_real": n_edges,
            "table_width": [int(g.neighbours.shape[1]) for g in hierarchy.graphs],
        }

        start = time.perf_counter()
        forward(params, features, hierarchy, config).block_until_ready()
        first = time.perf_counter() - start
        warm, times = timed(lambda: forward(params, features, hierarchy, config).block_until_ready(), repeats)
        row("forward_compile_cold", first - warm, "s", name, n_face, **shape)
        row("forward_warm", warm, "s", name, n_face, runs=[round(t, 4) for t in times], **shape)
        edges_config = config.replace(layout="edges")
        forward(params, features, hierarchy, edges_config).block_until_ready()
        edges_warm, edges_times = timed(lambda: forward(params, features, hierarchy, edges_config).block_until_ready(), repeats)
        row("forward_warm_edge_list_layouts", edges_warm, "s", name, n_face, runs=[round(t, 4) for t in edges_times],
            what="the same network with FeaSt over the plain edge list (no neighbour table)")
        row("forward_speedup_table_vs_edge_list", edges_warm / warm, "x", name, n_face)
        jax.clear_caches()
        start = time.perf_counter()
        forward(params, features, hierarchy, config).block_until_ready()
        row("forward_compile_persistent_cache", time.perf_counter() - start - warm, "s", name, n_face)
        row("peak_rss_after_forward", peak_rss_gib(), "GiB", name, n_face)

    if BACKWARD_MESH in inputs:
        features, hierarchy, n_face = inputs[BACKWARD_MESH]
        sample = jnp.asarray(np.random.default_rng(0).choice(n_face, N_SAMPLED, replace=False), jnp.int32)
        target = features[sample, :3]

        def loss(params, features, hierarchy, sample, target):
            predicted = unet.apply(params, features, hierarchy, config, sample)
            cosine = jnp.clip(jnp.sum(predicted * target, axis=1), -1 + 1e-6, 1 - 1e-6)
            return jnp.mean(jnp.degrees(jnp.arccos(cosine)))

        grad = jax.jit(jax.value_and_grad(loss))
        start = time.perf_counter()
        jax.block_until_ready(grad(params, features, hierarchy, sample, target))
        first = time.perf_counter() - start
        warm, times = timed(lambda: jax.block_until_ready(grad(params, features, hierarchy, sample, target)), repeats)
        row("value_and_grad_compile_cold", first - warm, "s", BACKWARD_MESH, n_face, sampled=N_SAMPLED)
        row("value_and_grad_warm", warm, "s", BACKWARD_MESH, n_face, sampled=N_SAMPLED, runs=[round(t, 4) for t in times])
        row("peak_rss_after_backward", peak_rss_gib(), "GiB", BACKWARD_MESH, n_face)

    if args.layers and "carter100K" in inputs:
        features, hierarchy, n_face = inputs["carter100K"]
        shapes = {"down0": 0, "fuse0": 0, "up0": 0, "down1": 1, "fuse1": 1, "bottom0": 2, "bottom1": 2}
        for name, level in shapes.items():
            d_in, d_out = unet.conv_shapes(config)[name]
            graph = hierarchy.graphs[level]
            x = jax.random.normal(jax.random.key(1), (graph.node_mask.shape[0], d_in))
            layer = feast.init_params(jax.random.key(2), d_in, d_out)
            for layout in ("aggregate_first", "transform_first", "edges_aggregate_first", "edges_transform_first"):
                f = jax.jit(lambda p, x, g, layout=layout: feast.feast(p, x, g, layout=layout))
                f(layer, x, graph).block_until_ready()
                warm, _ = timed(lambda: f(layer, x, graph).block_until_ready(), repeats)
                row("feast_layer_forward", warm, "s", "carter100K", n_face, layer=name, level=level,
                    d_in=d_in, d_out=d_out, layout=layout, auto=feast.pick_layout(d_in, d_out, 9))

    print(f"wrote {write_results('network', rows)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
