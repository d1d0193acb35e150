"""A frame per face for the first convolution: rotation invariance by construction, locally.

Why: the trained networks here are, to within 2-3 degrees, a one- or two-pass mean of the noisy
normals over each face's neighbourhood (``benchmarks/results/mean_filter.json``). A mean is the
one nonlinearity-free function that is right in every orientation; anything sharper (telling the
two sides of a crease apart) the network must learn separately for every orientation in which a
crease can appear, because it sees normals in the coordinates of the whole (sub)mesh. The
principal-axis frame of :mod:`jaxdenoise.frame` fixes the orientation of the whole shape, not of
its creases.

Here each face ``i`` gets its own rotation ``R_i`` (rows: the axes), and the first FeaSt
convolution sees every neighbour ``j`` in the frame of the face it is aggregated into:

    x_ij = [R_i n_j, R_i (c_j - c_i) / l]        (l: the mean distance between neighbours' barycentres)

- the third axis is the mean of the noisy normals over the neighbourhood (the face itself
  included), so a face on a flat part sees its neighbours' normals near ``+z`` whatever the
  orientation of the part; with ``rings=2`` the one-ring sums are summed again over the
  one-ring, a wider mean whose axis jitters less from face to face at high noise;
- the first axis is a reference direction projected on the plane normal to the third: the first
  principal axis of the barycentres (or the second, where the first is within 30 degrees of the
  third), so the frame turns with the mesh.

The features out of that convolution do not change when the mesh rotates, so neither does any
later layer; the head's normal, given in the face's frame, is rotated back with ``R_i^T``. The
frame takes no gradient. Offsets are scaled by ``l``, so the network does not see the mesh's size
either.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxdenoise import frame as frames
from jaxdenoise.graph import PaddedGraph

# Below this sine between the first principal axis and a face's mean normal, the second axis serves.
_PARALLEL_SINE = 0.5


def _unit(v: jnp.ndarray) -> jnp.ndarray:
    return v * jax.lax.rsqrt(jnp.maximum(jnp.sum(v * v, axis=-1, keepdims=True), 1e-24))


def local_frames(features: jnp.ndarray, graph: PaddedGraph, rings: int = 1) -> jnp.ndarray:
    """``[n_pad, 3, 3]`` rotations ``R_i`` (rows: the face's axes) from ``[normal, barycentre]``
    features; identity on padding rows. ``rings`` one-ring sums make the third axis. See the
    module docstring."""
    if rings < 1:
        raise ValueError(f"rings must be at least 1, got {rings}")
    features = jax.lax.stop_gradient(features)
    normals, centres = features[:, :3], features[:, 3:6]
    mask = graph.node_mask
    # Padding rows and edges are zero, so repeated sums stay on the real faces.
    summed = jnp.where(mask[:, None], normals, 0.0)
    for _ in range(rings):
        summed = jax.ops.segment_sum(summed[graph.senders], graph.receivers, num_segments=normals.shape[0],
                                     indices_are_sorted=True)
    z = _unit(jnp.where(mask[:, None], summed, jnp.array([0.0, 0.0, 1.0], summed.dtype)))
    axes = frames.principal_axes(centres, mask)
    first_sine = jnp.linalg.norm(jnp.cross(z, axes[0]), axis=-1, keepdims=True)
    reference = jnp.where(first_sine > _PARALLEL_SINE, axes[0], axes[1])
    x = _unit(reference - jnp.sum(reference * z, axis=-1, keepdims=True) * z)
    y = jnp.cross(z, x)
    rotation = jnp.stack([x, y, z], axis=1)
    return jnp.where(mask[:, None, None], rotation, jnp.eye(3, dtype=rotation.dtype))


def neighbour_scale(centres: jnp.ndarray, graph: PaddedGraph) -> jnp.ndarray:
    """The mean distance between the barycentres of neighbouring faces (real edges, no self-loops)."""
    centres = jax.lax.stop_gradient(centres)
    real = graph.node_mask[graph.receivers] & (graph.senders != graph.receivers)
    lengths = jnp.linalg.norm(centres[graph.senders] - centres[graph.receivers], axis=-1)
    return jnp.maximum(jnp.sum(jnp.where(real, lengths, 0.0)) / jnp.maximum(jnp.sum(real), 1), 1e-12)


def edge_features(features: jnp.ndarray, graph: PaddedGraph, rotation: jnp.ndarray,
                  extra_vectors: int = 0) -> tuple[jnp.ndarray, jnp.ndarray]:
    """``(own [n_pad, D], per_edge [n_edge_pad, D])``: each face's features in its own frame, and
    each edge's sender seen in its receiver's frame (``x_ij`` of the module docstring).
    ``extra_vectors`` triples from column 6 (a prefiltered normal) turn like the normal; the
    columns after them pass through. Padding rows and edges are zero."""
    s, r = graph.senders, graph.receivers
    scale = neighbour_scale(features[:, 3:6], graph)
    to_receiver = rotation[r]
    end = 6 + 3 * extra_vectors
    directions = [k for k in range(0, end, 3) if k != 3]  # every vector but the barycentre
    turned = {k: jnp.einsum("eab,eb->ea", to_receiver, features[s, k:k + 3]) for k in directions}
    turned[3] = jnp.einsum("eab,eb->ea", to_receiver, features[s, 3:6] - features[r, 3:6]) / scale
    per_edge = jnp.concatenate([turned[k] for k in range(0, end, 3)] + [features[s, end:]], axis=1)
    per_edge = jnp.where(graph.node_mask[r][:, None], per_edge, 0.0)
    mine = {k: jnp.einsum("nab,nb->na", rotation, features[:, k:k + 3]) for k in directions}
    mine[3] = jnp.zeros_like(features[:, 3:6])
    own = jnp.concatenate([mine[k] for k in range(0, end, 3)] + [features[:, end:]], axis=1)
    return jnp.where(graph.node_mask[:, None], own, 0.0), per_edge


def to_world(normals: jnp.ndarray, rotation: jnp.ndarray) -> jnp.ndarray:
    """``[n, 3]`` vectors given in each row's frame, back in the input's coordinates (``R_i^T v``)."""
    return jnp.einsum("nab,na->nb", rotation, normals)
