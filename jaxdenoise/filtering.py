"""Bilateral normal filtering on the facet graph (Zheng et al. 2011, local scheme), numpy only.

The strongest classic denoiser of the comparison (:mod:`jaxdenoise.baselines`) and the filter of
the refinement after the network (:mod:`jaxdenoise.refinement`), so it lives apart from both.
"""

from __future__ import annotations

import numpy as np

from jaxdenoise.facet_graph import facet_graph
from jaxdenoise.mesh import face_barycentres, face_normals_and_areas


def bilateral_normals(
    vertices: np.ndarray,
    faces: np.ndarray,
    sigma_spatial: float = 1.0,
    sigma_range: float = 0.35,
    normal_iterations: int = 10,
    graph=None,
) -> np.ndarray:
    """``[F, 3]`` face normals after bilateral filtering (Zheng et al. 2011, local scheme).

    n_i <- normalise(sum_j A_j W_s(|c_i - c_j|) W_r(|n_i - n_j|) n_j) over the faces j sharing a
    vertex with face i (the extended facet graph, i included), with Gaussians W_s of standard
    deviation ``sigma_spatial`` x the mean distance between the barycentres of adjacent faces, and
    W_r of standard deviation ``sigma_range`` (on |n_i - n_j|, in [0, 2]). Areas, barycentres and
    W_s come from the input mesh and stay fixed; W_r follows the filtered normals. ``graph``: the
    mesh's extended facet graph, where the caller has it already.
    """
    normals, areas = face_normals_and_areas(vertices, faces)
    centres = face_barycentres(vertices, faces)
    graph = facet_graph(faces, kind="extended") if graph is None else graph
    s, r = graph.senders, graph.receivers
    # Per-axis 1-D gathers of contiguous columns: faster than gathering [n_edge, 3] rows.
    distance2 = _squared_distances(np.ascontiguousarray(centres.T), s, r)
    off = s != r
    scale2 = (sigma_spatial * np.sqrt(distance2[off]).mean()) ** 2 if off.any() else 1.0
    fixed = areas[s] * np.exp(-distance2 / (2.0 * scale2))
    for _ in range(int(normal_iterations)):
        columns = np.ascontiguousarray(normals.T)
        weight = fixed * np.exp(_squared_distances(columns, s, r) * (-1.0 / (2.0 * sigma_range**2)))
        summed = np.stack([np.bincount(r, weight * column[s], minlength=len(faces)) for column in columns], axis=1)
        length = np.linalg.norm(summed, axis=1, keepdims=True)
        normals = np.divide(summed, length, out=normals.copy(), where=length > 0)
    return normals


def _squared_distances(columns: np.ndarray, s: np.ndarray, r: np.ndarray) -> np.ndarray:
    """``[n_edge]`` |p_s - p_r|^2 for points given as ``columns [3, n]``."""
    total = np.zeros(s.shape[0])
    for column in columns:
        d = column[s] - column[r]
        total += d * d
    return total
