"""Bilateral refinement of a denoised mesh: one round of bilateral normal filtering (Zheng et al.
2011, the local scheme of :func:`jaxdenoise.filtering.bilateral_normals`) on the mesh that the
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

The adaptive refinement (:func:`refine_adaptive`) picks one of two settings per mesh from the
mesh itself: how much of it is flat (:func:`flat_share`). Why: on the training meshes the best
setting splits by that share. Mostly flat CAD parts gain most from stronger filtering (more
passes, a narrower range weight), since their creases are few and far apart. Curved and detailed
meshes lose detail to it and want a lighter pass. The threshold and both settings
(:data:`ADAPTIVE`) were chosen on the same training cases (a test ties them to the benchmark).
"""

from __future__ import annotations

import numpy as np

from jaxdenoise import facet_graph, filtering, mesh, vertex_update
from jaxdenoise.options import REFINEMENTS

# sigma_spatial: x the mean distance between adjacent barycentres; sigma_range: on |n_i - n_j|;
# vertex_iterations: of the second vertex update. Measured best on the training meshes
# (refinement_train.json).
REFINEMENT = dict(sigma_spatial=2.0, sigma_range=0.45, normal_iterations=1, vertex_iterations=15)

# Two faces sharing an edge count as flat where their normals differ by less than this (degrees).
# Set once, not tuned: a few degrees is what a curved part's faces turn by from one to the next at
# these meshes' resolutions, while the residual noise on a plane after the vertex update is well
# under it; the threshold on the share is what bench_refinement chooses.
FLAT_ANGLE = 2.0

# The adaptive choice (refinement_train.json, its adaptive rows): meshes whose flat share is above
# the threshold get the flat setting, the others the general one.
ADAPTIVE = dict(threshold=0.423,
                flat=dict(sigma_spatial=2.0, sigma_range=0.3, normal_iterations=3, vertex_iterations=15),
                general=dict(sigma_spatial=2.0, sigma_range=0.6, normal_iterations=1, vertex_iterations=5))



def refine(vertices: np.ndarray, faces: np.ndarray, sigma_spatial: float = REFINEMENT["sigma_spatial"],
           sigma_range: float = REFINEMENT["sigma_range"], normal_iterations: int = REFINEMENT["normal_iterations"],
           vertex_iterations: int = REFINEMENT["vertex_iterations"], graph=None, direction=None) -> np.ndarray:
    """New vertex positions ``[n_vertex, 3]`` after bilateral refinement of the mesh
    ``(vertices, faces)``; the inputs are not modified.

    Args:
      vertices, faces: the mesh after the vertex update (any scale: the spatial Gaussian is
        relative to the mesh's own spacing); faces indexing missing vertices and used vertices
        with non-finite coordinates are refused (:func:`jaxdenoise.mesh.validate`).
      sigma_spatial, sigma_range, normal_iterations: the bilateral filter's
        (:func:`jaxdenoise.filtering.bilateral_normals`).
      vertex_iterations: iterations of the vertex update towards the filtered normals.
      graph: the mesh's extended facet graph, where the caller has it already.
      direction: viewing rays, which the vertex update keeps each vertex on (depth-only motion,
        :func:`jaxdenoise.vertex_update.update_vertices`); None: vertices move freely.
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
    normals = filtering.bilateral_normals(vertices, faces, sigma_spatial, sigma_range, normal_iterations, graph=graph)
    return vertex_update.update_vertices(vertices, faces, normals, iterations=int(vertex_iterations),
                                         direction=direction)


def flat_share(vertices: np.ndarray, faces: np.ndarray, dual=None) -> float:
    """The share of the pairs of faces that share an edge whose normals differ by less than
    :data:`FLAT_ANGLE`: near 1 for a flat-sided CAD part, near 0 for a finely detailed surface or
    a noisy one. Degenerate faces (no normal) count as not flat. 0 for a mesh without such pairs.
    ``dual``: the mesh's dual facet graph, where the caller has it already."""
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces)
    mesh.validate(vertices, faces)
    dual = facet_graph.facet_graph(faces, kind="dual") if dual is None else dual
    pairs = facet_graph.without_self_loops(dual)
    if pairs.senders.size == 0:
        return 0.0
    normals = mesh.face_normals_and_areas(vertices, faces)[0]
    # A zero (degenerate) normal is 90 degrees from any other here, so it never counts as flat.
    angles = mesh.normal_angles(normals[pairs.senders], normals[pairs.receivers])
    return float(np.mean(angles < FLAT_ANGLE))


def adaptive_setting(vertices: np.ndarray, faces: np.ndarray, adaptive: dict = ADAPTIVE, dual=None) -> dict:
    """The setting of :func:`refine` (its keyword arguments; None: no refinement) that the adaptive
    refinement uses for this mesh: ``adaptive["flat"]`` where its :func:`flat_share` is above
    ``adaptive["threshold"]``, else ``adaptive["general"]``. ``dual``: as in :func:`flat_share`."""
    return adaptive["flat"] if flat_share(vertices, faces, dual) > adaptive["threshold"] else adaptive["general"]


def refine_adaptive(vertices: np.ndarray, faces: np.ndarray, graph=None, dual=None, direction=None,
                    adaptive: dict = ADAPTIVE) -> np.ndarray:
    """:func:`refine` at the setting :func:`adaptive_setting` chooses for the mesh ``(vertices,
    faces)``, the mesh after the vertex update; the inputs are not modified. ``graph`` and
    ``dual``: the mesh's extended and dual facet graphs, where the caller has them already;
    ``direction``: as in :func:`refine`; ``adaptive``: the threshold and settings (a benchmark
    scoring another model passes the ones chosen for it)."""
    if graph is None:  # both graphs from one sparse product, once the mesh is known to be valid
        mesh.validate(np.asarray(vertices, dtype=np.float64), np.asarray(faces))
        graph, dual = facet_graph.extended_and_dual(np.asarray(faces))
    setting = adaptive_setting(vertices, faces, adaptive, dual=dual)
    if setting is None:  # the benchmark may choose no refinement for one side
        return np.array(vertices, dtype=np.float64)
    return refine(vertices, faces, graph=graph, direction=direction, **setting)


def run(refinement: str, vertices: np.ndarray, faces: np.ndarray, graphs=None, direction=None,
        adaptive: dict = ADAPTIVE) -> np.ndarray:
    """The refinement named ``refinement`` (one of :data:`REFINEMENTS`) of the mesh after the
    vertex update; ``"none"`` returns the vertices as they are (the paper's pipeline).
    ``graphs``: ``facet_graph.extended_and_dual(faces)``, where the caller has them already;
    ``direction``: viewing rays the refinement's vertex update keeps vertices on (:func:`refine`);
    ``adaptive``: as in :func:`refine_adaptive`."""
    graph, dual = (None, None) if graphs is None else graphs
    if refinement == "bilateral":
        return refine(vertices, faces, graph=graph, direction=direction, **REFINEMENT)
    if refinement == "adaptive":
        return refine_adaptive(vertices, faces, graph=graph, dual=dual, direction=direction, adaptive=adaptive)
    if refinement == "none":
        return np.asarray(vertices, dtype=np.float64)
    raise ValueError(f"refinement must be one of {REFINEMENTS}, got {refinement!r}")
