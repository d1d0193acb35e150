"""Coarse versions of training meshes (``TrainConfig.coarse_fraction``; not in the paper).

The training meshes hold 3.6k-97k faces and most of them resolve a crease with many faces on each
side, while coarse CAD parts (part_Lp: 8.5k faces) have creases a few faces apart, which the
network's neighbourhoods then straddle. A coarse version is the clean mesh decimated by quadric
edge collapse (Garland and Heckbert), which keeps sharp edges where it can, to a share of its
faces; its examples get fresh noise in the coarse mesh's own edge lengths, like any other.

Decimation comes from ``fast_simplification`` (the quadric decimator that trimesh itself calls):
a careful collapse that keeps the surface manifold and its orientation is far more than this
project should write for one training option.
"""

from __future__ import annotations

import numpy as np

from jaxdenoise.training.examples import TrainingMesh

# Below this many faces a coarse version is too small to cut patches from or to learn from.
MIN_FACES = 500


def coarse_version(m: TrainingMesh, ratio: float) -> TrainingMesh:
    """``m`` decimated to about ``ratio`` of its faces, as a :class:`TrainingMesh` named
    ``NAME_coarse`` of the same category, with no real noisy versions (they follow the fine
    mesh's vertices) and the run's levels. ``m`` is left as it is."""
    try:
        import fast_simplification
    except ImportError as error:  # an optional dependency: only this training option needs it
        raise ImportError("coarse examples need the fast_simplification package "
                          "(pip install 'jaxdenoise[research]')") from error
    if not 0.0 < ratio < 1.0:
        raise ValueError(f"the coarse ratio must lie in (0, 1), got {ratio}")
    vertices, faces = fast_simplification.simplify(np.ascontiguousarray(m.vertices, dtype=np.float64),
                                                   np.ascontiguousarray(m.faces, dtype=np.int64),
                                                   target_reduction=1.0 - ratio)
    vertices, faces = _without_degenerate(np.asarray(vertices, np.float64), np.asarray(faces, np.int64))
    if len(faces) < MIN_FACES:
        raise ValueError(f"{m.name}: its coarse version at ratio {ratio} has {len(faces)} faces (of {m.n_faces}), "
                         f"under {MIN_FACES}; use a larger coarse_ratio")
    return TrainingMesh(f"{m.name}_coarse", vertices, faces, {}, m.category, None)


def _without_degenerate(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Drops faces that repeat a vertex or have no area, then the vertices no face uses."""
    distinct = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
    corners = vertices[faces]
    area2 = np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1)
    scale = np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0)) if len(vertices) else 1.0
    faces = faces[distinct & (area2 > 1e-12 * scale**2)]
    used, inverse = np.unique(faces, return_inverse=True)
    return vertices[used], inverse.reshape(-1, 3).astype(np.int64)
