"""Test and benchmark helpers that other modules' tests may reuse.

:data:`TINY` is the small network the tests run (the machinery, not the quality);
:func:`tiny_train_config` a training run of it that compiles in seconds.

:func:`morton_hierarchy` builds a three-level hierarchy without Graclus (which lives in
``jaxdenoise.coarsening``): nodes are sorted along a Morton (Z-order) curve of their barycentres
and every run of ``group`` consecutive nodes becomes one coarse node. Good enough to exercise the
network's shapes and cost (clusters are spatially compact, about ``1/group`` of the nodes per
level), not a substitute for the paper's coarsening.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import trimesh

from jaxdenoise import facet_graph as fg
from jaxdenoise import graph as pg
from jaxdenoise import mesh as jm
from jaxdenoise import unet

# Small enough to compile in seconds: tests check the machinery, not the quality.
TINY = unet.UNetConfig(m=4, widths=(8, 16, 16), head_width=32)


def morton_clusters(points: np.ndarray, group: int = 4) -> tuple[np.ndarray, int]:
    """``(cluster [n] int32, n_coarse)``: runs of ``group`` nodes along the Z-order curve.

    Ties in the code are broken by index, so the result depends only on the points' positions
    and (for exact ties) their order.
    """
    order = jm.morton_order(points)
    cluster = np.empty(points.shape[0], dtype=np.int32)
    cluster[order] = np.arange(points.shape[0], dtype=np.int32) // group
    return cluster, int(-(-points.shape[0] // group))


def cluster_means(values: np.ndarray, cluster: np.ndarray, n_coarse: int) -> np.ndarray:
    """``[n_coarse, ...]`` mean of ``values`` over each cluster."""
    sums = np.zeros((n_coarse,) + values.shape[1:])
    np.add.at(sums, cluster, values)
    counts = np.bincount(cluster, minlength=n_coarse).reshape((-1,) + (1,) * (values.ndim - 1))
    return sums / np.maximum(counts, 1)


def morton_hierarchy(faces: np.ndarray, barycentres: np.ndarray, levels: int = 3, group: int = 4):
    """The unpadded hierarchy ``(graphs, clusters)`` of a mesh, finest first."""
    graphs = [fg.facet_graph(faces)]
    clusters = []
    points = barycentres
    for _ in range(levels - 1):
        cluster, n_coarse = morton_clusters(points, group)
        coarse, _ = fg.coarse_graph(graphs[-1], cluster, n_coarse)
        graphs.append(coarse)
        clusters.append(cluster)
        points = cluster_means(points, cluster, n_coarse)
    return graphs, clusters


def mesh_inputs(mesh: trimesh.Trimesh, spatial_order: bool = False):
    """``(features [n_face_pad, 6] float32, padded Hierarchy of numpy arrays, n_face)``.

    Features are ``[normal, barycentre]`` of the prepared (centred, unit-diagonal) mesh. With
    ``spatial_order`` the faces are first sorted along the Morton curve (row k is face
    ``order[k]``), so that neighbours sit close in memory: the network's gathers run several
    times faster on CPU (see benchmarks/bench_network.py).
    """
    prepared = jm.prepare(mesh)
    faces = prepared.faces
    barycentres = jm.face_barycentres(prepared.vertices, faces)
    if spatial_order:
        faces = faces[jm.morton_order(barycentres)]
        barycentres = jm.face_barycentres(prepared.vertices, faces)
    normals, _ = jm.face_normals_and_areas(prepared.vertices, faces)
    graphs, clusters = morton_hierarchy(faces, barycentres)
    hierarchy = pg.pad_hierarchy(graphs, clusters)
    n_pad = hierarchy.graphs[0].node_mask.shape[0]
    features = pg.pad_rows(np.concatenate([normals, barycentres], axis=1).astype(np.float32), n_pad)
    return features, hierarchy, prepared.n_faces


def icosphere_inputs(subdivisions: int = 2):
    """:func:`mesh_inputs` of a trimesh icosphere (20 * 4**subdivisions faces)."""
    return mesh_inputs(trimesh.creation.icosphere(subdivisions=subdivisions))


def noisy_icosphere_on_device():
    """A noisy icosphere(2) (320 faces) with a Morton hierarchy, on the device:
    ``(features, hierarchy, n_face)``."""
    ico = trimesh.creation.icosphere(2)
    rng = np.random.default_rng(0)
    noisy = trimesh.Trimesh(ico.vertices + 0.02 * rng.normal(size=ico.vertices.shape), ico.faces, process=False)
    features, hierarchy, n_face = mesh_inputs(noisy)
    return jnp.asarray(features), pg.to_device(hierarchy), n_face


def fixed_objective_losses(run, example, steps: int) -> list[float]:
    """The losses of ``steps`` training steps of ``run`` (a ``TrainConfig``) from its fresh
    parameters, all on one example with the same rotation and loss faces: a fixed objective,
    which a working step must lower."""
    # Here, so that the helpers above import without the training code.
    from jaxdenoise.training.checkpoint import init_state
    from jaxdenoise.training.losses import step_arguments, train_step_for

    state = init_state(run)
    step = train_step_for(run)
    args = step_arguments(example, run, np.random.default_rng(0))
    params, opt_state, losses = state.params, state.opt_state, []
    for _ in range(steps):
        params, opt_state, loss = step(params, opt_state, *args)
        losses.append(float(loss))
    return losses


def tiny_train_config(**changes):
    """A few steps of :data:`TINY` on examples of at most 1280 faces, no validation, quiet."""
    from jaxdenoise.training.config import TrainConfig

    base = TrainConfig(steps=4, learning_rate=1e-2, patch_faces=1280, sampled_faces=128, pool_size=2,
                       validation_every=0, log_every=100, network=TINY)
    return base.replace(**changes)


def identity_head(params, config):
    """``params`` with a level-0 head that returns each face's own input normal, for a network with
    ``config.head_sees_normal``: zero on the U-Net's features, and the pair (n, -n) through the
    leaky ReLU, since lrelu(t) - lrelu(-t) = (1 + slope) t. In any frame (the normal goes in and
    comes out in the same one)."""
    import jax.numpy as jnp

    w0 = config.widths[0]
    hidden = np.zeros((w0 + 3, config.head_width), np.float32)
    hidden[w0:, :3], hidden[w0:, 3:6] = np.eye(3), -np.eye(3)
    out = np.zeros((config.head_width, 3), np.float32)
    out[:3], out[3:6] = np.eye(3), -np.eye(3)
    out /= 1.0 + config.negative_slope
    head = {"hidden": {"w": jnp.asarray(hidden), "b": jnp.zeros(config.head_width)},
            "out": {"w": jnp.asarray(out), "b": jnp.zeros(3)}}
    return {**params, "head0": head}


def leaves_equal(a, b) -> bool:
    """Whether two pytrees of arrays have the same structure and exactly the same values."""
    return (jax.tree_util.tree_structure(a) == jax.tree_util.tree_structure(b)
            and all(np.array_equal(np.asarray(x), np.asarray(y))
                    for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b))))


# unet.apply jitted once for every test module: an eager run of the network compiles each of its
# operations apart, which is far slower than compiling it whole.
apply_jit = jax.jit(unet.apply, static_argnames="config")


def noisy_sphere_example(seed: int = 0):
    """A training example of a 320-face icosphere with Gaussian noise of 0.02 on every coordinate."""
    from jaxdenoise.training.examples import make_example

    sphere = trimesh.creation.icosphere(2)
    noisy = np.asarray(sphere.vertices) + 0.02 * np.random.default_rng(seed).normal(size=sphere.vertices.shape)
    return make_example(noisy, np.asarray(sphere.vertices), np.asarray(sphere.faces))
