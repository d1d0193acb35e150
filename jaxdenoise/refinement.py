"""Bilateral refinement of a denoised mesh: one round of bilateral normal filtering (Zheng et al.
2011, the local scheme of :func:`jaxdenoise.baselines.bilateral_normals`) on the mesh that the
vertex update produced, then the vertex update again towards the filtered normals.

This is a step after the paper's pipeline, not part of it. Why it is there: the network predicts
each face's normal from its neighbourhood, separately, so neighbouring predictions disagree by a
little, and the vertex update, which fits the vertices to every incident face's plane at once,
turns that disagreement into face-to-face roughness. One bilateral pass averages it out within
each smooth part, while its range weight keeps the two sides of a crease apart; another vertex
update then fits the positions to the filtered normals.

The parameters, :data:`REFINEMENT`, were chosen on the 24 training meshes with the bundled model
(``python -m benchmarks.bench_refinement``, ``benchmarks/results/refinement_train.json``; a test
ties them to its best row), as the tuned baselines choose theirs.
"""

from __future__ import annotations

import numpy as np

from jaxdenoise import baselines, mesh, vertex_update

# sigma_spatial: x the mean distance between adjacent barycentres; sigma_range: on |n_i - n_j|;
# vertex_iterations: of the second vertex update. Measured best on the training meshes
# (refinement_train.json).
REFINEMENT = dict(sigma_spatial=2.0, sigma_range=0.45, normal_iterations=1, vertex_iterations=15)

REFINEMENTS = ("bilateral", "none")


def refine(vertices: np.ndarray, faces: np.ndarray, sigma_spatial: float = REFINEMENT["sigma_spatial"],
           sigma_range: float = REFINEMENT["sigma_range"], normal_iterations: int = REFINEMENT["normal_iterations"],
           vertex_iterations: int = REFINEMENT["vertex_iterations"], graph=None) -> np.ndarray:
    """New vertex positions ``[n_vertex, 3]`` after bilateral refinement of the mesh
    ``(vertices, faces)``; the inputs are not modified.

    Args:
      vertices, faces: the mesh after the vertex update (any scale: the spatial Gaussian is
        relative to the mesh's own spacing); faces indexing missing vertices and used vertices
        with non-finite coordinates are refused (:func:`jaxdenoise.mesh.validate`).
      sigma_spatial, sigma_range, normal_iterations: the bilateral filter's
        (:func:`jaxdenoise.baselines.bilateral_normals`).
      vertex_iterations: iterations of the vertex update towards the filtered normals.
      graph: the mesh's extended facet graph, where the caller has it already.
    """
    for name, value in (("sigma_spatial", sigma_spatial), ("sigma_range", sigma_range)):
        if not np.isfinite(value) or value <= 0:
            raise ValueError(f"refinement {name} must be a positive number, got {value!r}")
    for name, value in (("normal_iterations", normal_iterations), ("vertex_iterations", vertex_iterations)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
            raise ValueError(f"refinement {name} must be a whole number >= 0, got {value!r}")
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces)
    mesh.validate(vertices, faces)
    normals = baselines.bilateral_normals(vertices, faces, sigma_spatial, sigma_range, normal_iterations, graph=graph)
    return vertex_update.update_vertices(vertices, faces, normals, iterations=int(vertex_iterations))
