"""Overlapping breadth-first patches of the facet graph (paper 6.2), numpy/scipy only.

Inference on a large mesh runs the network patch by patch so memory stays bounded: each patch is
a *core* of faces whose predictions it owns (every face is owned by exactly one patch) plus a
*halo*, the ``halo_rings`` breadth-first rings of the facet graph around the core, which gives the
core's faces their neighbourhood. Cores grow breadth-first over unowned faces; the next core
starts next to the faces already owned, so cores tile the surface instead of leaving islands.

Breadth-first rings are vectorised: the neighbours of a set of faces are the column indices of
its rows in the sparse adjacency (a sparse matrix-indicator product restricted to the set's rows),
so a ring costs time in proportion to the set, not to the mesh.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from jaxdenoise.facet_graph import FacetGraph


class Patch(NamedTuple):
    """One inference patch.

    Attributes:
      face_ids: ``[p]`` int64, global face ids in the patch, ascending.
      core_mask: ``[p]`` bool, True on the faces whose prediction this patch owns.
    """

    face_ids: np.ndarray
    core_mask: np.ndarray


def adjacency(graph: FacetGraph) -> sp.csr_matrix:
    """``[n_node, n_node]`` CSR 0/1 matrix; row i holds the senders of receiver i."""
    data = np.ones(graph.senders.shape[0], dtype=np.int8)
    matrix = sp.csr_matrix((data, (graph.receivers, graph.senders)), shape=(graph.n_node, graph.n_node))
    matrix.sum_duplicates()
    return matrix


def _neighbours(matrix: sp.csr_matrix, nodes: np.ndarray) -> np.ndarray:
    """Unique nodes adjacent to ``nodes`` (sorted; includes ``nodes`` themselves only via self-loops)."""
    if nodes.size == 0:
        return nodes
    return np.unique(matrix[nodes].indices)


def rings(matrix: sp.csr_matrix, nodes: np.ndarray, n_rings: int) -> np.ndarray:
    """Sorted ids of ``nodes`` and every node within ``n_rings`` breadth-first steps of them."""
    inside = np.zeros(matrix.shape[0], dtype=bool)
    inside[nodes] = True
    frontier = np.asarray(nodes, dtype=np.int64)
    for _ in range(n_rings):
        reached = _neighbours(matrix, frontier)
        frontier = reached[~inside[reached]]
        if frontier.size == 0:
            break
        inside[frontier] = True
    return np.flatnonzero(inside)


def _bfs_order(matrix: sp.csr_matrix, seed: int, allowed: np.ndarray, limit: int) -> np.ndarray:
    """Up to ``limit`` allowed nodes in breadth-first order from ``seed`` (ring by ring, each ring
    ascending); only ``allowed`` nodes are entered."""
    visited = ~allowed.copy()
    visited[seed] = True
    order = [np.array([seed], dtype=np.int64)]
    count = 1
    frontier = order[0]
    while count < limit:
        reached = _neighbours(matrix, frontier)
        frontier = reached[~visited[reached]]
        if frontier.size == 0:
            break
        visited[frontier] = True
        order.append(frontier)
        count += frontier.size
    return np.concatenate(order)[:limit]


def make_patches(graph: FacetGraph, max_faces: int, halo_rings: int, seed: int = 0) -> list[Patch]:
    """Covers the mesh with overlapping patches; every face is owned by exactly one patch.

    Args:
      graph: the facet graph the network uses (its rings define the halo).
      max_faces: the most faces a patch should hold, core plus halo.
      halo_rings: breadth-first rings of halo around each core (the network's receptive field,
        in rings of ``graph``, for the core's predictions to equal whole-mesh ones).
      seed: the face the first core grows from.

    Returns:
      Patches in the order they were grown. With ``graph.n_node <= max_faces``, a single patch of
      every face (inference then equals whole-mesh inference exactly). Otherwise each core is the
      longest breadth-first prefix whose core plus halo fits in ``max_faces``; a core has at least
      one face, so a patch exceeds ``max_faces`` only where the halo of one face already does.
    """
    n = graph.n_node
    if max_faces < 1:
        raise ValueError(f"max_faces must be at least 1, got {max_faces}")
    if not 0 <= seed < max(n, 1):
        raise ValueError(f"seed face {seed} is not in [0, {n})")
    if n <= max_faces:
        return [Patch(np.arange(n, dtype=np.int64), np.ones(n, dtype=bool))]
    matrix = adjacency(graph)
    owned = np.zeros(n, dtype=bool)
    # Unowned faces next to owned ones: where the next core starts, so cores stay contiguous.
    boundary = np.zeros(n, dtype=bool)
    patches = []
    next_seed = seed
    while True:
        candidates = _bfs_order(matrix, next_seed, ~owned, max_faces)
        # The closure (core + halo) of a breadth-first prefix only grows with the prefix, so a
        # bisection finds the longest prefix that fits.
        low, high = 1, candidates.size
        best = rings(matrix, candidates[:1], halo_rings)
        full = rings(matrix, candidates, halo_rings)
        if full.size <= max_faces:
            low, best = high, full
        while low < high:
            middle = (low + high + 1) // 2
            closure = rings(matrix, candidates[:middle], halo_rings)
            if closure.size <= max_faces:
                low, best = middle, closure
            else:
                high = middle - 1
        core = candidates[:low]
        owned[core] = True
        core_mask = np.zeros(best.size, dtype=bool)
        core_mask[np.searchsorted(best, core)] = True
        patches.append(Patch(best.astype(np.int64), core_mask))
        boundary[_neighbours(matrix, core)] = True
        boundary &= ~owned
        if owned.all():
            return _absorb_small_cores(matrix, patches, max_faces, halo_rings)
        next_seed = int(np.argmax(boundary)) if boundary.any() else int(np.argmin(owned))


def _absorb_small_cores(matrix: sp.csr_matrix, patches: list[Patch], max_faces: int, halo_rings: int) -> list[Patch]:
    """Merges each small core (a pocket left between grown cores) into a neighbouring patch
    whose core plus the pocket still fits with its halo, saving one network call per pocket."""
    small_limit = max(max_faces // 8, 1)
    cores = [patch.face_ids[patch.core_mask] for patch in patches]
    owner = np.empty(matrix.shape[0], dtype=np.int64)
    for index, core in enumerate(cores):
        owner[core] = index
    alive = [True] * len(cores)
    closures = [patch.face_ids for patch in patches]
    for index in sorted(range(len(cores)), key=lambda i: cores[i].size):
        if cores[index].size >= small_limit:
            break
        touching = np.unique(owner[_neighbours(matrix, cores[index])])
        for other in sorted(touching[touching != index], key=lambda i: cores[i].size):
            merged = np.concatenate([cores[other], cores[index]])
            closure = rings(matrix, merged, halo_rings)
            if closure.size <= max_faces:
                cores[other], closures[other] = merged, closure
                owner[cores[index]] = other
                alive[index] = False
                break
    result = []
    for index in range(len(cores)):
        if alive[index]:
            core_mask = np.zeros(closures[index].size, dtype=bool)
            core_mask[np.searchsorted(closures[index], cores[index])] = True
            result.append(Patch(closures[index].astype(np.int64), core_mask))
    return result


def training_patch(graph: FacetGraph, n_faces: int, rng: np.random.Generator, matrix: sp.csr_matrix | None = None) -> np.ndarray:
    """Sorted ids of about ``n_faces`` faces grown breadth-first from a random seed face.

    The last ring is cut to reach exactly ``min(n_faces, graph.n_node)`` faces; where the seed's
    component is smaller, growth continues from a new random seed among the faces not yet taken.
    Pass ``matrix`` (:func:`adjacency`) to reuse it across calls.
    """
    n = graph.n_node
    if n_faces >= n:
        return np.arange(n, dtype=np.int64)
    matrix = adjacency(graph) if matrix is None else matrix
    taken = np.zeros(n, dtype=bool)
    count = 0
    while count < n_faces:
        free = np.flatnonzero(~taken)
        start = int(free[rng.integers(free.size)])
        grown = _bfs_order(matrix, start, ~taken, n_faces - count)
        taken[grown] = True
        count += grown.size
    return np.flatnonzero(taken)


def submesh(vertices: np.ndarray, faces: np.ndarray, face_ids: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The mesh of ``faces[face_ids]`` with its own vertex numbering.

    Returns:
      ``(sub_vertices [m, 3], sub_faces [len(face_ids), 3], vertex_ids [m])``: ``vertex_ids`` are
      the used vertices, ascending, so ``vertices[vertex_ids] == sub_vertices`` and
      ``vertex_ids[sub_faces] == faces[face_ids]``; faces keep the order of ``face_ids``.
    """
    picked = np.asarray(faces)[np.asarray(face_ids)]
    vertex_ids, sub_faces = np.unique(picked, return_inverse=True)
    return np.asarray(vertices)[vertex_ids], sub_faces.reshape(picked.shape).astype(faces.dtype), vertex_ids
