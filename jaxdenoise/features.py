"""What the network sees of a (sub)mesh: face order, coarsening hierarchy and padded inputs (numpy).

    faces in Morton order -> Graclus hierarchy (3 levels, 2 steps each) -> [normal, barycentre]
         per face (paper 6.1), the border channel (7.3) and the noise channel where asked -> padded
         to the ladder buckets of :mod:`jaxdenoise.graph`

Inference (:mod:`jaxdenoise.pipeline`) and training (:mod:`jaxdenoise.training`) both build their
inputs here, so the network is trained on exactly what it later sees.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from jaxdenoise import coarsening, graph, mesh

N_FEATURES = 6
# With the border channel (paper 7.3): a seventh column, 1 on faces with an edge on the mesh's
# boundary (:func:`jaxdenoise.mesh.border_faces`), 0 elsewhere.
N_FEATURES_WITH_BORDER = 7
# With the noise channel (not in the paper): one more column after those, the same value on every
# face: the input's estimated noise level (:func:`jaxdenoise.noise_level.noise_channel`).


class NetworkInputs(NamedTuple):
    """What the network needs for one (sub)mesh, padded, in numpy.

    Attributes:
      order: ``[n_face]`` the Morton permutation: row k of the padded arrays is face ``order[k]``.
      features: ``[n_face_pad, 6 to 8]`` float32 inputs (:func:`face_features`), zero on padding.
      hierarchy: the padded :class:`jaxdenoise.graph.Hierarchy` (numpy arrays).
    """

    order: np.ndarray
    features: np.ndarray
    hierarchy: graph.Hierarchy


def face_features(vertices: np.ndarray, faces: np.ndarray, facet_graph, border: np.ndarray | None = None,
                  noise: float | None = None) -> np.ndarray:
    """``[n_face, 6]`` float32: unit normal then barycentre of each face (paper 6.1); with
    ``border [n_face]`` bool, a column more: 1.0 on border faces, 0.0 elsewhere (7.3); with
    ``noise`` (a finite number >= 0), a last column holding it on every face.

    ``vertices`` are normalised (centred, unit bounding-box diagonal); the neighbours in
    ``facet_graph`` stand in for the normal of a zero-area face.
    """
    normals = mesh.filled_face_normals(vertices, faces, facet_graph.senders, facet_graph.receivers)
    columns = [normals, mesh.face_barycentres(vertices, faces)]
    if border is not None:
        border = np.asarray(border)
        if border.shape != (len(faces),):
            raise ValueError(f"border must mark each of the {len(faces)} faces, got shape {list(border.shape)}")
        columns.append(border.astype(np.float64)[:, None])
    if noise is not None:
        columns.append(np.full((len(faces), 1), _checked_noise(noise)))
    return np.concatenate(columns, axis=1).astype(np.float32)


def _checked_noise(noise) -> float:
    if not (np.isscalar(noise) and np.isreal(noise) and np.isfinite(noise) and noise >= 0):
        raise ValueError(f"noise must be a finite level >= 0, got {noise!r}")
    return float(noise)


def network_inputs(vertices: np.ndarray, faces: np.ndarray, graph_kind: str = "extended", seed: int = 0,
                   border: np.ndarray | None = None, noise: float | None = None) -> NetworkInputs:
    """Preprocessing of one (sub)mesh: Morton order, Graclus hierarchy (``seed`` orders its first
    visit), features, padding.

    ``border [n_face]`` bool, in the order of ``faces``, adds the border channel. It is the
    caller's because it belongs to the whole mesh: a patch (inference's or training's) has an
    outline of its own, where the whole mesh has none, and those faces must not be marked.
    ``noise`` adds the noise channel (:func:`face_features`).

    The network is equivariant to face order, so faces are visited along a Morton curve, which
    keeps graph neighbours close in memory (faster gathers on large meshes).
    """
    if noise is not None:  # before the hierarchy, the expensive part
        _checked_noise(noise)
    order = mesh.morton_order(mesh.face_barycentres(vertices, faces))
    faces = faces[order]
    if border is not None:
        border = np.asarray(border)
        if border.shape != (len(order),):
            raise ValueError(f"border must mark each of the {len(order)} faces, got shape {list(border.shape)}")
        border = border[order]
    h = coarsening.mesh_hierarchy(vertices, faces, kind=graph_kind, seed=seed, levels=3, steps_per_level=2)
    features = face_features(vertices, faces, h.graphs[0], border, noise)
    padded = graph.pad_hierarchy(h.graphs, h.clusters)
    return NetworkInputs(order, graph.pad_rows(features, padded.graphs[0].node_mask.shape[0]), padded)
