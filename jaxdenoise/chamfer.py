"""The loss of learning from unregistered data (paper 6.4, eq. 7-8): a Chamfer distance on vertices.

    L = L_acc + L_comp
    L_acc  = mean over denoised vertices of the distance to the nearest ground-truth vertex
    L_comp = mean over ground-truth vertices of the distance to the nearest denoised vertex

Distances are unsquared, as in the paper. Each side's queries may be a random sample (the authors
draw 500 vertices per side at every step, see shared/docs/reference.md); a sampled query is still
matched against *every* valid point of the other side. Matching a sample against a sample of the
other side would add the spacing of 500 random points on the surface to every distance, which
is several times the accuracy being learnt, so the gradient would mostly chase the sampling.

The nearest-neighbour search runs under ``stop_gradient`` in chunks of queries (``lax.map``), so
memory is ``chunk_size x n_target`` whatever the number of queries, and nothing of the search is
kept for the backward pass. The argmin is piecewise constant, so the gradient of the loss is that of
the distance of each chosen pair, taken after the search on the gathered positions; it reaches both
sides (the completeness term pulls the denoised vertex nearest to each ground-truth vertex).

Everything works on padded arrays with masks; padding never changes the value.
"""

from __future__ import annotations

from typing import Sequence

import jax
import jax.numpy as jnp

from jaxdenoise import implicit_update, vertex_update

DEFAULT_SAMPLES = 500
DEFAULT_CHUNK = 512
# On squared distances: the distance of a pair is sqrt(d^2 + EPS) - sqrt(EPS), exactly 0 for
# identical points, with a finite gradient there (0) and a bias under 1e-6 (the unit diagonal of
# a prepared mesh) elsewhere.
DEFAULT_EPS = 1e-12


def safe_distance(a: jnp.ndarray, b: jnp.ndarray, eps: float = DEFAULT_EPS) -> jnp.ndarray:
    """``[n]`` distance between rows of ``[n, 3]`` arrays, smooth and NaN-free at ``a == b``."""
    diff = a - b
    squared = jnp.sum(diff * diff, axis=-1)
    return jnp.sqrt(squared + eps) - jnp.sqrt(jnp.asarray(eps, squared.dtype))


def nearest_indices(
    queries: jnp.ndarray,
    targets: jnp.ndarray,
    target_mask: jnp.ndarray | None = None,
    chunk_size: int | None = DEFAULT_CHUNK,
) -> jnp.ndarray:
    """``[n_query]`` int32 index of the nearest valid target of each query (no gradient).

    Args:
      queries: ``[n_query, 3]``.
      targets: ``[n_target, 3]``.
      target_mask: ``[n_target]`` bool, True on real targets (None: all). With no real target the
        result is 0 for every query; callers mask such cases out.
      chunk_size: queries per ``lax.map`` step (static); None searches all queries at once. Memory
        is about ``chunk_size * n_target * 3`` floats.
    """
    queries = jax.lax.stop_gradient(queries)
    targets = jax.lax.stop_gradient(targets)
    n_query = queries.shape[0]
    if target_mask is None:
        target_mask = jnp.ones(targets.shape[0], dtype=bool)

    def search(chunk):
        # Differences, not |q|^2 - 2 q.t + |t|^2: the expansion cancels terms of size |x|^2 and
        # can pick the wrong one of two near neighbours in float32.
        diff = chunk[:, None, :] - targets[None, :, :]
        squared = jnp.sum(diff * diff, axis=-1)
        return jnp.argmin(jnp.where(target_mask[None, :], squared, jnp.inf), axis=1).astype(jnp.int32)

    if chunk_size is None or chunk_size >= n_query:
        return search(queries)
    n_chunk = -(-n_query // chunk_size)
    padded = jnp.zeros((n_chunk * chunk_size, 3), queries.dtype).at[:n_query].set(queries)
    found = jax.lax.map(search, padded.reshape(n_chunk, chunk_size, 3))
    return found.reshape(-1)[:n_query]


def nearest_distances(
    queries: jnp.ndarray,
    targets: jnp.ndarray,
    target_mask: jnp.ndarray | None = None,
    chunk_size: int | None = DEFAULT_CHUNK,
    eps: float = DEFAULT_EPS,
) -> jnp.ndarray:
    """``[n_query]`` distance from each query to its nearest valid target, differentiable in both."""
    index = nearest_indices(queries, targets, target_mask, chunk_size)
    return safe_distance(queries, targets[index], eps)


def sample_rows(key: jax.Array | None, mask: jnp.ndarray, n_samples: int | None) -> tuple[jnp.ndarray, jnp.ndarray]:
    """``(rows [k] int32, valid [k] bool)``: up to ``n_samples`` distinct rows where ``mask`` holds.

    Uniform without replacement (the top ``k`` of random scores, real rows first), jit-able with
    ``n_samples`` static. With ``key`` None, or ``n_samples`` None or at least the number of rows,
    every row is returned. ``valid`` is False on the filler rows drawn when fewer than ``k`` rows
    are real.
    """
    n = mask.shape[0]
    if key is None or n_samples is None or n_samples >= n:
        return jnp.arange(n, dtype=jnp.int32), mask
    scores = jnp.where(mask, jax.random.uniform(key, (n,)), -1.0)
    _, rows = jax.lax.top_k(scores, int(n_samples))
    return rows.astype(jnp.int32), mask[rows]


def _masked_mean(values: jnp.ndarray, mask: jnp.ndarray) -> jnp.ndarray:
    values = jnp.where(mask, values, 0.0)
    return jnp.sum(values) / jnp.maximum(jnp.sum(mask.astype(values.dtype)), 1.0)


def chamfer_terms(
    points: jnp.ndarray,
    points_mask: jnp.ndarray,
    target_points: jnp.ndarray,
    target_mask: jnp.ndarray,
    *,
    key: jax.Array | None = None,
    n_samples: int | None = DEFAULT_SAMPLES,
    chunk_size: int | None = DEFAULT_CHUNK,
    eps: float = DEFAULT_EPS,
) -> tuple[jnp.ndarray, jnp.ndarray]:
    """``(accuracy, completeness)`` of eq. 7 and 8, scalars.

    Args:
      points: ``[n, 3]`` denoised vertices; ``points_mask [n]`` bool, True on real ones.
      target_points: ``[m, 3]`` ground-truth vertices; ``target_mask [m]`` bool.
      key: draws ``n_samples`` queries on each side (split in two); None uses every vertex.
      n_samples: queries per side (static); None: all.
      chunk_size, eps: see :func:`nearest_indices` and :func:`safe_distance`.

    Returns:
      the mean distance from the (sampled) denoised vertices to the nearest ground-truth vertex,
      and from the (sampled) ground-truth vertices to the nearest denoised vertex.
    """
    key_points, key_target = (None, None) if key is None else jax.random.split(key)
    rows, valid = sample_rows(key_points, points_mask, n_samples)
    accuracy = _masked_mean(nearest_distances(points[rows], target_points, target_mask, chunk_size, eps), valid)
    rows, valid = sample_rows(key_target, target_mask, n_samples)
    completeness = _masked_mean(nearest_distances(target_points[rows], points, points_mask, chunk_size, eps), valid)
    return accuracy, completeness


def chamfer_loss(
    points: jnp.ndarray,
    points_mask: jnp.ndarray,
    target_points: jnp.ndarray,
    target_mask: jnp.ndarray,
    **kwargs,
) -> jnp.ndarray:
    """``L_acc + L_comp`` (paper 6.4); arguments as in :func:`chamfer_terms`."""
    accuracy, completeness = chamfer_terms(points, points_mask, target_points, target_mask, **kwargs)
    return accuracy + completeness


def vertex_mask(faces: jnp.ndarray, face_mask: jnp.ndarray, n_vertex: int) -> jnp.ndarray:
    """``[n_vertex]`` bool: the vertices of at least one real face (padding vertices are not)."""
    corner_real = jnp.broadcast_to(face_mask[:, None], faces.shape)
    return jnp.zeros(n_vertex, dtype=bool).at[faces.reshape(-1)].max(corner_real.reshape(-1))


def _loss_of_denoised(denoised, faces, face_mask, target_points, target_mask, key, n_samples, chunk_size, eps):
    """Chamfer loss of a vertex-updated padded mesh: only vertices of real faces take part."""
    mask = vertex_mask(faces, face_mask, denoised.shape[0])
    return chamfer_loss(denoised, mask, target_points, target_mask, key=key, n_samples=n_samples,
                        chunk_size=chunk_size, eps=eps)


def unregistered_loss(
    normals: jnp.ndarray,
    vertices: jnp.ndarray,
    faces: jnp.ndarray,
    face_mask: jnp.ndarray,
    target_points: jnp.ndarray,
    target_mask: jnp.ndarray,
    *,
    key: jax.Array | None = None,
    n_samples: int | None = DEFAULT_SAMPLES,
    iterations: int = vertex_update.DEFAULT_ITERATIONS,
    remat: bool = True,
    chunk_size: int | None = DEFAULT_CHUNK,
    eps: float = DEFAULT_EPS,
    solver: str = "scan",
    strength: float = implicit_update.DEFAULT_STRENGTH,
) -> jnp.ndarray:
    """Chamfer loss of the mesh that vertex updating (eq. 6) builds from predicted ``normals``.

    Differentiable in ``normals`` end to end (through ``iterations`` scan steps, recomputed in the
    backward pass with ``remat``). Jit with ``n_samples``, ``iterations``, ``remat``,
    ``chunk_size`` static.

    Args:
      normals: ``[F_pad, 3]`` predicted unit face normals (the network's output), padding ignored.
      vertices, faces, face_mask: the noisy padded mesh (:func:`jaxdenoise.vertex_update.pad_mesh`),
        in the frame of ``target_points``.
      target_points, target_mask: ``[m, 3]`` ground-truth vertices and ``[m]`` bool; they need not
        correspond to ``vertices`` in number or order.
      key, n_samples, chunk_size, eps: as in :func:`chamfer_terms`.
      solver: ``"scan"`` (``iterations`` steps of eq. 6, the paper) or ``"implicit"`` (the
        proximal solve of :mod:`jaxdenoise.implicit_update` with ``strength``, differentiated
        implicitly; ``iterations`` and ``remat`` are then unused).
    """
    if solver == "implicit":
        denoised = implicit_update.implicit_update_padded(vertices, faces, normals, face_mask, strength)
    elif solver == "scan":
        denoised = vertex_update.update_vertices_padded(vertices, faces, normals, face_mask, iterations, remat)
    else:
        raise ValueError(f"solver must be 'scan' or 'implicit', got {solver!r}")
    return _loss_of_denoised(denoised, faces, face_mask, target_points, target_mask, key, n_samples, chunk_size, eps)


def multiscale_unregistered_loss(
    normals_per_level: Sequence[jnp.ndarray],
    clusters_per_level: Sequence[jnp.ndarray],
    vertices: jnp.ndarray,
    faces: jnp.ndarray,
    face_mask: jnp.ndarray,
    target_points: jnp.ndarray,
    target_mask: jnp.ndarray,
    *,
    key: jax.Array | None = None,
    n_samples: int | None = DEFAULT_SAMPLES,
    iterations: Sequence[int] = vertex_update.DEFAULT_MULTISCALE_ITERATIONS,
    remat: bool = True,
    chunk_size: int | None = DEFAULT_CHUNK,
    eps: float = DEFAULT_EPS,
) -> jnp.ndarray:
    """As :func:`unregistered_loss` with multi-scale updating (eq. 9-10), coarsest level first.

    ``normals_per_level`` and ``clusters_per_level`` are those of
    :func:`jaxdenoise.vertex_update.multiscale_update_padded` (the multi-scale U-Net's outputs and
    the padded hierarchy's clusters); ``iterations`` is static.
    """
    denoised = vertex_update.multiscale_update_padded(
        vertices, faces, face_mask, normals_per_level, clusters_per_level, tuple(iterations), remat
    )
    return _loss_of_denoised(denoised, faces, face_mask, target_points, target_mask, key, n_samples, chunk_size, eps)
