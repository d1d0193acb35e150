"""Mesh preparation: validation, vertex merging, normalisation and the roles of faces (numpy and scipy, no JAX).

Conventions: vertices are float64 ``[n_vertex, 3]``, faces are int64 ``[n_face, 3]`` with
counter-clockwise winding seen from outside, so ``cross(v1 - v0, v2 - v0)`` points outwards.

The network sees a mesh centred on the origin with a bounding-box diagonal of 1 (paper 6.2);
:class:`PreparedMesh` keeps what is needed to map results back to the caller's frame and vertex
numbering exactly.
"""

from __future__ import annotations

import dataclasses
import functools
import warnings
from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components


class MeshError(ValueError):
    """A mesh that jaxdenoise cannot process; the message names the problem and the counts."""


class MeshWarning(UserWarning):
    """A mesh, or a part of one, that jaxdenoise returns as it is rather than risk damaging it."""


# Faces whose area is below this fraction of the squared bounding-box diagonal have no usable
# normal (a float64 cross product of coordinates of order 1 is exact to about 1e-16).
DEGENERATE_AREA = 1e-14

# The network coarsens three levels, each merging up to four nodes of the level above (two Graclus
# steps), so a coarsest node stands for up to 16 faces. A connected part with fewer faces than four
# coarsest nodes gives the network no context to tell noise from shape: it is left as it is.
MIN_COMPONENT_FACES = 64


@dataclass(frozen=True)
class PreparedMesh:
    """A validated, vertex-merged, normalised copy of a caller's mesh.

    Attributes:
      vertices: ``[n_vertex, 3]`` float64, merged vertices in normalised coordinates.
      faces: ``[n_face, 3]`` int64 into ``vertices``; the caller's faces in the caller's order.
      original_to_merged: ``[n_original_vertex]`` int64, the merged vertex of each caller vertex.
      centre: ``[3]`` the caller-frame point that maps to the origin.
      scale: the caller-frame length that maps to 1 (the bounding-box diagonal).
      degenerate: ``[n_face]`` bool, faces of (near) zero area, whose normal is undefined.
      still: ``[n_vertex]`` bool, merged vertices that must come back exactly as they were: on no
        face, or in a connected part too small for the network (:data:`MIN_COMPONENT_FACES`).
    """

    vertices: np.ndarray
    faces: np.ndarray
    original_to_merged: np.ndarray
    centre: np.ndarray
    scale: float
    degenerate: np.ndarray
    still: np.ndarray | None = None

    @property
    def n_faces(self) -> int:
        return int(self.faces.shape[0])

    def to_caller_frame(self, vertices: np.ndarray) -> np.ndarray:
        """Maps merged normalised vertices ``[n_vertex, 3]`` to the caller's frame and numbering."""
        vertices = np.asarray(vertices, dtype=np.float64)
        return vertices[self.original_to_merged] * self.scale + self.centre

    def without_repeated_faces(self) -> "PreparedMesh":
        """This mesh with each face once, the first of its copies (:func:`repeated_faces`); the rest
        (vertices, numbering, frame) is shared, so results map back to the caller as before. A copy
        adds nothing, yet would crowd the network's neighbourhoods with a second (possibly
        reversed) normal at the same place. The vertex update ignores copies anyway."""
        keep = ~repeated_faces(self.faces)
        if keep.all():
            return self
        return dataclasses.replace(self, faces=self.faces[keep], degenerate=self.degenerate[keep])

    @functools.cached_property
    def border(self) -> np.ndarray:
        """``[n_face]`` bool, :func:`border_faces` of this mesh, computed once (denoise's check
        and the network's border channel both read it)."""
        return border_faces(self.faces)

    @property
    def too_small(self) -> bool:
        """True where no vertex may move: the whole mesh is too small for the network."""
        return self.still is not None and bool(self.still.all())

    def to_trimesh(
        self, vertices: np.ndarray, original_faces: np.ndarray, original_vertices: np.ndarray | None = None
    ) -> trimesh.Trimesh:
        """A new caller-frame mesh with ``original_faces`` (the caller's faces, same order).

        With ``original_vertices`` (the caller's), the :attr:`still` vertices take them back
        exactly, without the rounding of the normalisation and its inverse.
        """
        out = self.to_caller_frame(vertices)
        if original_vertices is not None and self.still is not None:
            keep = self.still[self.original_to_merged]
            out[keep] = np.asarray(original_vertices, dtype=np.float64)[keep]
        return trimesh.Trimesh(vertices=out, faces=np.array(original_faces), process=False)


def face_normals_and_areas(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit face normals ``[n_face, 3]`` (zero for degenerate faces) and areas ``[n_face]``."""
    corners = vertices[faces]
    cross = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    double_area = np.linalg.norm(cross, axis=1)
    normals = np.divide(cross, double_area[:, None], out=np.zeros_like(cross), where=double_area[:, None] > 0)
    return normals, 0.5 * double_area


def normal_angles(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``[n]`` angle in degrees between matching rows of two ``[n, 3]`` arrays of unit normals.

    ``atan2(|a x b|, a . b)`` is accurate near 0 and 180 degrees, where arccos of a rounded cosine
    is not (identical normals give exactly 0). A zero normal (a degenerate face) gives 90.
    """
    sine = np.linalg.norm(np.cross(a, b), axis=1)
    cosine = np.einsum("ij,ij->i", a, b)
    degenerate = ~(np.any(a != 0, axis=1) & np.any(b != 0, axis=1))
    return np.where(degenerate, 90.0, np.degrees(np.arctan2(sine, cosine)))


def degenerate_faces(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """``[n_face]`` bool: faces with a repeated vertex index or an area at most
    :data:`DEGENERATE_AREA` x the squared bounding-box diagonal of the vertices faces use."""
    repeated = (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 2] == faces[:, 0])
    used = vertices[np.unique(faces)]
    diagonal2 = float(np.sum((used.max(axis=0) - used.min(axis=0)) ** 2)) if len(used) else 0.0
    return repeated | (face_normals_and_areas(vertices, faces)[1] <= DEGENERATE_AREA * diagonal2)


def repeated_faces(faces: np.ndarray) -> np.ndarray:
    """``[n_face]`` bool: faces on the same three vertices as an earlier face (either winding)."""
    corners = np.sort(faces, axis=1)
    order = np.lexsort(corners.T[::-1])  # stable: among equal rows the earliest comes first
    ranked = corners[order]
    same = np.zeros(len(faces), dtype=bool)
    same[1:] = (ranked[1:] == ranked[:-1]).all(axis=1)
    out = np.zeros(len(faces), dtype=bool)
    out[order] = same
    return out


def update_roles(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """How each face takes part in the vertex update: ``(active [n_face], held [n_face])`` bool.

    Inactive: faces with no normal of their own (:func:`degenerate_faces`), whose plane would
    still pull their vertices, and copies of an earlier face (:func:`repeated_faces`), which would
    count twice. Their vertices are placed by the other faces, or stay put if they have none.
    Held: active faces on an edge that more than two active faces share (a fin, a non-manifold
    junction). Their neighbourhood is not a surface, so a normal predicted or filtered from it
    is unreliable (a fin is taken for noise and folded down); they keep their own plane.
    """
    faces = np.asarray(faces, dtype=np.int64)
    active = ~(degenerate_faces(vertices, faces) | repeated_faces(faces))
    held = np.zeros(len(faces), dtype=bool)
    ids = np.flatnonzero(active)
    if ids.size:
        held[ids[(_edge_use(faces[ids]) > 2).any(axis=0)]] = True
    return active, held


def _edge_use(faces: np.ndarray) -> np.ndarray:
    """``[3, n_face]`` how many of ``faces`` use each face's edges (0-1, 1-2, 2-0), undirected."""
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    keys = edges.min(axis=1) * (int(faces.max()) + 1) + edges.max(axis=1)
    _, inverse, counts = np.unique(keys, return_inverse=True, return_counts=True)
    return counts[inverse.reshape(-1)].reshape(3, -1)


def small_component_vertices(n_vertex: int, faces: np.ndarray, active: np.ndarray,
                             min_faces: int = MIN_COMPONENT_FACES) -> np.ndarray:
    """``[n_vertex]`` bool: vertices of connected parts (faces joined through shared vertices)
    with fewer than ``min_faces`` active faces, and vertices on no face."""
    faces = np.asarray(faces, dtype=np.int64)
    rows = np.repeat(np.arange(len(faces)), 3)
    incidence = coo_matrix((np.ones(rows.size), (rows, faces.reshape(-1))), shape=(len(faces), n_vertex)).tocsr()
    # Vertices joined through a shared face: the components of incidence^T incidence.
    _, label = connected_components(incidence.T @ incidence, directed=False)
    face_label = label[faces[:, 0]]
    size = np.bincount(face_label[active], minlength=label.max() + 1)
    used = np.zeros(n_vertex, dtype=bool)
    used[faces.reshape(-1)] = True
    return (size[label] < min_faces) | ~used


def face_barycentres(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """``[n_face, 3]`` mean of each face's three corners."""
    return vertices[faces].mean(axis=1)


def unique_edges(faces: np.ndarray) -> np.ndarray:
    """``[n_edge, 2]`` the undirected edges of the mesh, each once, smaller index first (none for
    no faces)."""
    if len(faces) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    low, high = edges.min(axis=1).astype(np.int64), edges.max(axis=1).astype(np.int64)
    # One integer key per edge: a 1-D unique is several times faster than unique(axis=0).
    n = int(faces.max()) + 1
    keys = np.unique(low * n + high)
    return np.stack([keys // n, keys % n], axis=1)


def border_faces(faces: np.ndarray) -> np.ndarray:
    """``[n_face]`` bool: faces with an edge that no other face shares (an edge of a hole or of
    the mesh's outline). Edges are undirected, so two faces of opposite winding share theirs; an
    edge of three or more faces is not a border. The network's border channel
    (:attr:`jaxdenoise.unet.UNetConfig.border_channel`, paper 7.3) marks these faces."""
    faces = np.asarray(faces, dtype=np.int64)
    if faces.shape[0] == 0:
        return np.zeros(0, dtype=bool)
    return (_edge_use(faces) == 1).any(axis=0)


def mean_edge_length(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Mean length over the unique undirected edges of the mesh."""
    edges = unique_edges(faces)
    return float(np.linalg.norm(vertices[edges[:, 0]] - vertices[edges[:, 1]], axis=1).mean())


def morton_order(points: np.ndarray, bits: int = 10) -> np.ndarray:
    """``[n]`` a permutation that sorts ``points [n, 3]`` along a Z-order (Morton) curve.

    Faces stored in this order are near their graph neighbours in memory, which makes the
    network's gathers several times faster on large meshes than the arbitrary order of a file.
    Ties keep their index order, so the permutation depends only on the points.
    """
    low, high = points.min(axis=0), points.max(axis=0)
    span = np.where(high > low, high - low, 1.0)
    quantised = ((points - low) / span * ((1 << bits) - 1)).astype(np.uint64)
    code = np.zeros(points.shape[0], dtype=np.uint64)
    for bit in range(bits):
        for axis in range(3):
            code |= ((quantised[:, axis] >> np.uint64(bit)) & np.uint64(1)) << np.uint64(3 * bit + axis)
    return np.argsort(code, kind="stable")


def merge_duplicate_vertices(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Merges vertices at bit-identical positions (an OBJ split along UV seams becomes one surface).

    Returns ``(merged_vertices [m, 3], merged_faces [n_face, 3], original_to_merged [n_vertex])``.
    Only exact duplicates merge: distinct vertices a rounding error apart are real geometry.
    """
    merged, first_index, inverse = np.unique(vertices, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    # Keep the merged vertices in the order of their first appearance, so that a mesh with no
    # duplicates keeps its own vertex numbering.
    order = np.argsort(first_index, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    return merged[order], rank[inverse][faces], rank[inverse]


def _as_arrays(mesh) -> tuple[np.ndarray, np.ndarray]:
    if not isinstance(mesh, trimesh.Trimesh):
        raise MeshError(f"expected a trimesh.Trimesh, got {type(mesh).__name__}")
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces)
    if faces.ndim != 2 or faces.shape[0] == 0:
        raise MeshError(f"the mesh has no faces ({len(vertices)} vertices, 0 faces)")
    if faces.shape[1] != 3:
        raise MeshError(f"faces must be triangles, got {faces.shape[1]} indices per face")
    if vertices.ndim != 2 or vertices.shape[1] != 3:
        raise MeshError(f"vertices must have shape [n, 3], got {vertices.shape}")
    return vertices, faces.astype(np.int64)


def validate(vertices: np.ndarray, faces: np.ndarray) -> None:
    """Refuses what no result could be computed for, naming the problem and the count.

    Handled, not refused: several components, open boundaries, non-manifold edges (the facet
    graph and the vertex update need none of these properties).
    """
    bad_index = (faces < 0) | (faces >= len(vertices))
    if bad_index.any():
        n_bad = int(bad_index.any(axis=1).sum())
        raise MeshError(
            f"{n_bad} of {len(faces)} faces index missing vertices (indices must lie in [0, {len(vertices) - 1}])"
        )
    finite = np.isfinite(vertices).all(axis=1)
    used = np.zeros(len(vertices), dtype=bool)
    used[faces.reshape(-1)] = True
    n_bad = int((~finite & used).sum())
    if n_bad:
        raise MeshError(f"{n_bad} of {int(used.sum())} vertices used by faces have non-finite coordinates")


def prepare(mesh: trimesh.Trimesh) -> PreparedMesh:
    """Validates, merges duplicate vertices and normalises a mesh; the input is not modified.

    Raises :class:`MeshError` (a ``ValueError``) naming the problem and the count for: not a
    ``trimesh.Trimesh``, no faces, faces indexing missing vertices, non-finite coordinates, and
    all vertices at one point. Zero-area faces are handled (real scans have a few): they are
    flagged in ``degenerate`` and take their input normal from their neighbours. Connected parts
    too small for the network are flagged in ``still``, with a :class:`MeshWarning`.
    """
    vertices, faces = _as_arrays(mesh)
    validate(vertices, faces)
    merged_vertices, merged_faces, original_to_merged = merge_duplicate_vertices(vertices, faces)
    # Vertices no face uses do not move and do not count towards the bounding box.
    used = np.unique(merged_faces)
    low, high = merged_vertices[used].min(axis=0), merged_vertices[used].max(axis=0)
    centre = 0.5 * (low + high)
    scale = float(np.linalg.norm(high - low))
    if not scale > 0:
        raise MeshError(f"all {len(used)} vertices used by faces lie at one point")
    normalised = (merged_vertices - centre) / scale
    _, areas = face_normals_and_areas(normalised, merged_faces)
    active, _ = update_roles(normalised, merged_faces)
    still = small_component_vertices(len(normalised), merged_faces, active)
    _warn_small(still, merged_faces, active)
    return PreparedMesh(
        vertices=normalised,
        faces=merged_faces,
        original_to_merged=original_to_merged,
        centre=centre,
        scale=scale,
        degenerate=areas <= DEGENERATE_AREA,
        still=still,
    )


def _warn_small(still: np.ndarray, faces: np.ndarray, active: np.ndarray) -> None:
    small = still[faces[:, 0]]
    if small.all():
        warnings.warn(f"the mesh has {int(active.sum())} usable faces, fewer than the network needs per connected "
                      f"part ({MIN_COMPONENT_FACES}); it is returned unchanged", MeshWarning, stacklevel=3)
    elif small.any():
        warnings.warn(f"{int(small.sum())} of {len(faces)} faces lie in connected parts of fewer than "
                      f"{MIN_COMPONENT_FACES} usable faces; those parts are returned unchanged", MeshWarning, stacklevel=3)


def filled_face_normals(
    vertices: np.ndarray, faces: np.ndarray, senders: np.ndarray, receivers: np.ndarray
) -> np.ndarray:
    """Unit face normals ``[n_face, 3]`` where degenerate faces take their neighbours' normal.

    A zero-area face has no normal of its own; the area-weighted sum of the normals of the faces
    it shares a vertex with (``senders -> receivers`` edges of the facet graph) stands in for it.
    A degenerate face whose neighbours are all degenerate keeps (0, 0, 1) so inputs stay unit.
    """
    normals, areas = face_normals_and_areas(vertices, faces)
    degenerate = np.linalg.norm(normals, axis=1) == 0
    if not degenerate.any():
        return normals
    weighted = normals * areas[:, None]
    summed = np.zeros_like(normals)
    np.add.at(summed, receivers, weighted[senders])
    length = np.linalg.norm(summed, axis=1, keepdims=True)
    fill = np.divide(summed, length, out=np.tile([0.0, 0.0, 1.0], (len(faces), 1)), where=length > 0)
    return np.where(degenerate[:, None], fill, normals)
