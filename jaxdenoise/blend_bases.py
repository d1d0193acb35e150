"""The normals the level-0 head blends (``UNetConfig.filter_blend``, ``blend_bilateral``): a face's
noisy normal, its 1..K-pass neighbourhood means and its 1..B-pass bilateral normal filterings over
the facet graph. Fixed filters of the input, with no parameters; the network only weighs them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp

from jaxdenoise.graph import PaddedGraph

if TYPE_CHECKING:  # the config is only read here; unet imports this module
    from jaxdenoise.unet import UNetConfig


def unit(v: jnp.ndarray, eps: float = 1e-12) -> jnp.ndarray:
    """Rows scaled to unit length; a zero row stays zero (finite gradient there too)."""
    return v * jax.lax.rsqrt(jnp.maximum(jnp.sum(v * v, axis=-1, keepdims=True), eps))


def neighbourhood_means(normals: jnp.ndarray, graph: PaddedGraph, passes: int) -> jnp.ndarray:
    """``[n_node_pad, 3] -> [n_node_pad, passes + 1, 3]``: the normals themselves, then their
    normalised neighbourhood mean over ``graph`` (the facet graph's self-loops count each face once
    in its own) after 1, 2, ..., ``passes`` passes. Zero on padding nodes."""
    out, current = [normals], normals
    for _ in range(passes):
        summed = jax.ops.segment_sum(current[graph.senders], graph.receivers, num_segments=normals.shape[0],
                                     indices_are_sorted=True)
        current = jnp.where(graph.node_mask[:, None], unit(summed), 0.0)
        out.append(current)
    return jnp.stack(out, axis=1)


# The bilateral passes of UNetConfig.blend_bilateral: the spatial and range deviations that the
# bilateral baseline was tuned to at n2 on the training meshes (benchmarks/results/baselines.json).
BLEND_BILATERAL = dict(sigma_spatial=1.0, sigma_range=0.6)


def bilateral_passes(normals: jnp.ndarray, barycentres: jnp.ndarray, graph: PaddedGraph, passes: int,
                     sigma_spatial: float = BLEND_BILATERAL["sigma_spatial"],
                     sigma_range: float = BLEND_BILATERAL["sigma_range"],
                     patch: jnp.ndarray | None = None) -> jnp.ndarray:
    """``[n_node_pad, 3] -> [n_node_pad, passes, 3]``: the normals after 1, 2, ..., ``passes``
    passes of bilateral normal filtering over ``graph`` (Zheng et al. 2011's local scheme, as
    :func:`jaxdenoise.baselines.bilateral_normals`, but every face weighing the same: the network
    sees no areas). Spatial weights use the barycentres' distances against ``sigma_spatial`` times
    their mean over the graph's edges; range weights follow the filtered normals. Zero on padding.
    ``patch``: ``[n_node_pad]`` int, for a graph of several disjoint patches (a training batch),
    the patch of each node; the mean spacing is then each patch's own, over its edges.
    """
    s, r = graph.senders, graph.receivers
    n = normals.shape[0]
    off = (s != r).astype(normals.dtype)  # self-loops and padding edges (all self-loops) are not spacings
    distance2 = jnp.sum((barycentres[s] - barycentres[r]) ** 2, axis=1)
    length = jnp.sqrt(jnp.where(off > 0, distance2, 1.0)) * off
    if patch is None:
        spacing = jnp.sum(length) / jnp.maximum(jnp.sum(off), 1.0)
    else:  # patch ids lie below n, so n segments always suffice; an edge's patch is its receiver's
        edge_patch = patch[r]
        per_patch = jax.ops.segment_sum(length, edge_patch, num_segments=n) / jnp.maximum(
            jax.ops.segment_sum(off, edge_patch, num_segments=n), 1.0)
        spacing = per_patch[edge_patch]
    scale2 = jnp.maximum((sigma_spatial * spacing) ** 2, 1e-30)
    fixed = jnp.exp(-distance2 / (2.0 * scale2))
    out, current = [], normals
    for _ in range(passes):
        difference2 = jnp.sum((current[s] - current[r]) ** 2, axis=1)
        weight = fixed * jnp.exp(-difference2 / (2.0 * sigma_range ** 2))
        summed = jax.ops.segment_sum(weight[:, None] * current[s], r, num_segments=n, indices_are_sorted=True)
        current = jnp.where(graph.node_mask[:, None], unit(summed), 0.0)
        out.append(current)
    return jnp.stack(out, axis=1)


def blending_normals(features: jnp.ndarray, graph: PaddedGraph, config: UNetConfig,
                     patch: jnp.ndarray | None = None) -> jnp.ndarray:
    """``[n_node_pad, config.blend_bases, 3]``: what the level-0 head blends, from the noisy
    normals and barycentres of ``features``: the normals, their 1..K-pass means, then their
    1..B-pass bilateral filterings (``patch``: see :func:`bilateral_passes`)."""
    bases = neighbourhood_means(features[:, :3], graph, config.filter_blend)
    if config.blend_bilateral:
        bilateral = bilateral_passes(features[:, :3], features[:, 3:6], graph, config.blend_bilateral, patch=patch)
        bases = jnp.concatenate([bases, bilateral], axis=1)
    return bases
