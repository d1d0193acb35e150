"""The graph of a mesh's faces (paper 5.1), built in numpy/scipy.

Nodes are faces. In the extended dual (the default) a face is linked to every face that shares a
vertex with it; in the plain dual, to the faces that share an edge. Every node is also linked to
itself, since the FeaSt support region S_i contains i (paper eq. 1).

Edges are directed pairs ``(sender j, receiver i)`` sorted by receiver, so that a segment sum over
receivers gathers each node's support region.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import scipy.sparse as sp


class FacetGraph(NamedTuple):
    """An unpadded face graph.

    Attributes:
      senders: ``[n_edge]`` int32, the neighbour j whose features flow along the edge.
      receivers: ``[n_edge]`` int32, the node i that aggregates; sorted ascending.
      n_node: the number of faces.
    """

    senders: np.ndarray
    receivers: np.ndarray
    n_node: int


def face_vertex_incidence(faces: np.ndarray, n_vertex: int | None = None) -> sp.csr_matrix:
    """``[n_face, n_vertex]`` sparse 0/1 matrix: entry (f, v) is 1 where face f uses vertex v."""
    n_face = faces.shape[0]
    n_vertex = int(faces.max()) + 1 if n_vertex is None else n_vertex
    rows = np.repeat(np.arange(n_face), 3)
    incidence = sp.csr_matrix((np.ones(3 * n_face, dtype=np.int32), (rows, faces.reshape(-1))), shape=(n_face, n_vertex))
    # A face that repeats a vertex (degenerate, allowed by mesh.prepare) would sum to 2 there and
    # count one shared vertex as two, linking vertex-only neighbours in the plain dual.
    incidence.data[:] = 1
    return incidence


def facet_graph(faces: np.ndarray, kind: str = "extended") -> FacetGraph:
    """Builds the face graph with self-loops.

    Args:
      faces: ``[n_face, 3]`` vertex indices.
      kind: ``"extended"`` (faces sharing a vertex, paper 5.1, the default) or ``"dual"`` (faces
        sharing an edge).
    """
    if kind not in ("extended", "dual"):
        raise ValueError(f"kind must be 'extended' or 'dual', got {kind!r}")
    return _from_shared(_shared_vertices(faces), kind, faces.shape[0])


def extended_and_dual(faces: np.ndarray) -> tuple[FacetGraph, FacetGraph]:
    """``(facet_graph(faces, "extended"), facet_graph(faces, "dual"))`` from one sparse product."""
    shared = _shared_vertices(faces)
    return _from_shared(shared.copy(), "extended", faces.shape[0]), _from_shared(shared, "dual", faces.shape[0])


def _shared_vertices(faces: np.ndarray) -> sp.csr_matrix:
    # (A A^T)[i, j] counts the vertices faces i and j share: >= 1 for the extended dual, >= 2 for
    # the plain dual; the diagonal (3) gives the self-loops.
    incidence = face_vertex_incidence(faces)
    return (incidence @ incidence.T).tocsr()


def _from_shared(shared: sp.csr_matrix, kind: str, n_face: int) -> FacetGraph:
    """The graph of ``kind`` from the shared-vertex counts (modified in place)."""
    if kind == "dual":
        rows = np.repeat(np.arange(shared.shape[0]), np.diff(shared.indptr))
        # The diagonal stays even for a face whose three indices are one vertex (a degenerate
        # face prepare lets through), so every node keeps its self-loop.
        shared.data[(shared.data < 2) & (rows != shared.indices)] = 0
        shared.eliminate_zeros()
    shared.sort_indices()
    receivers = np.repeat(np.arange(shared.shape[0], dtype=np.int32), np.diff(shared.indptr))
    return FacetGraph(senders=shared.indices.astype(np.int32), receivers=receivers, n_node=n_face)


def without_self_loops(graph: FacetGraph) -> FacetGraph:
    keep = graph.senders != graph.receivers
    return FacetGraph(graph.senders[keep], graph.receivers[keep], graph.n_node)


def degrees(graph: FacetGraph) -> np.ndarray:
    """``[n_node]`` number of incoming edges (with the self-loop where the graph has one)."""
    return np.bincount(graph.receivers, minlength=graph.n_node)


def coarsening_weights(
    graph: FacetGraph, normals: np.ndarray, barycentres: np.ndarray, mean_edge: float, eps: float = 1e-3
) -> np.ndarray:
    """Edge weights of paper eq. 4 for each edge of ``graph``: ``[n_edge]`` float64.

    ``max(n_x . n_y, eps) * exp(-|c_x - c_y|^2 / (2 l_e^2))``: close faces with similar normals
    are grouped first. The floor applies to the normal term only, as in the paper (the authors'
    code floors the whole product; see reference.md), so neighbours across a sharp crease stay
    connected with a small weight.
    """
    s, r = graph.senders, graph.receivers
    # Per-axis 1-D gathers with in-place arithmetic: about twice as fast as einsum over gathered
    # [n_edge, 3] arrays, which matters at a million edges.
    n, c = np.ascontiguousarray(normals.T), np.ascontiguousarray(barycentres.T)
    agreement = n[0][s] * n[0][r] + n[1][s] * n[1][r] + n[2][s] * n[2][r]
    np.maximum(agreement, eps, out=agreement)
    distance2 = np.zeros(s.shape[0])
    for axis in range(3):
        d = c[axis][s] - c[axis][r]
        distance2 += d * d
    distance2 *= -1.0 / (2.0 * mean_edge**2)
    np.exp(distance2, out=distance2)
    return agreement * distance2


def coarse_graph(graph: FacetGraph, cluster: np.ndarray, n_coarse: int, weights: np.ndarray | None = None):
    """The graph of clusters: coarse nodes a and b are linked where any fine edge joins them.

    Args:
      graph: the fine graph (self-loops or not).
      cluster: ``[graph.n_node]`` int, the coarse node of each fine node, in ``[0, n_coarse)``.
      n_coarse: the number of coarse nodes.
      weights: optional ``[n_edge]`` fine edge weights; coarse weights are their sums (paper 5.2).

    Returns:
      ``(coarse FacetGraph with a self-loop on every coarse node, coarse weights [n_coarse_edge]
      or None)``; a coarse self-loop's weight sums the weights inside its cluster.
    """
    s, r = cluster[graph.senders], cluster[graph.receivers]
    data = np.ones(s.shape[0]) if weights is None else np.asarray(weights, dtype=np.float64)
    # Self-loops with weight 0 are added so that every coarse node is in its own support region.
    s = np.concatenate([s, np.arange(n_coarse)])
    r = np.concatenate([r, np.arange(n_coarse)])
    data = np.concatenate([data, np.zeros(n_coarse)])
    summed = sp.csr_matrix((data, (r, s)), shape=(n_coarse, n_coarse))
    summed.sum_duplicates()
    summed.sort_indices()
    receivers = np.repeat(np.arange(n_coarse, dtype=np.int32), np.diff(summed.indptr))
    coarse = FacetGraph(senders=summed.indices.astype(np.int32), receivers=receivers, n_node=n_coarse)
    return coarse, (None if weights is None else summed.data.copy())
