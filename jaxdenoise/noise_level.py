"""Do no harm: how noisy the input is, estimated from the mesh alone, and a bound on how far the
denoiser may move each vertex because of it (numpy only).

Why: on a clean mesh the bundled network's normals are out of distribution where the mesh is
unlike its training data (coarse CAD tessellations with long thin triangles, very coarse
polyhedra), and the vertex update integrates their errors into large shape changes. Noise of
standard deviation sigma along the normals can only explain a vertex moving by a few sigma, so
the denoised position of each vertex is kept within ``NOISE_BOUND x`` (options.py) the estimated sigma of its input
position; a clean mesh (sigma near 0) comes back nearly as it is, a noisy one is left to the
network.

The estimate (:func:`noise_sigma`) is the smaller of two robust ones, each measured on the input,
each an over-estimate wherever the mesh has geometry it cannot explain:

- ``smooth``: per vertex, the normal component of its umbrella Laplacian minus the mean of its
  neighbours' (a second difference, in which a smooth surface's curvature cancels and per-vertex
  noise does not); the median over the vertices. Zero on regular and finely sampled smooth
  meshes, large on coarse CAD, whose vertices all sit on creases.
- ``planar``: per face, the smallest angle between its normal and that of a face sharing one of
  its edges; the median over the faces, converted to a displacement with the mean edge length.
  Zero on tessellated CAD (every face has a coplanar neighbour), large on curved meshes.

Both are calibrated (:data:`SMOOTH_PER_SIGMA`, :data:`PLANAR_PER_SIGMA`) so that on a plane with
i.i.d. Gaussian noise of standard deviation sigma along its normal they read sigma.

One exception: a depth camera quantises depth, so its scans have terraces, faces exactly coplanar
with a neighbour on a noisy surface, where ``planar`` reads zero as on clean CAD. A scan is open
(its border is where the view ends), and the clean open meshes whose ``planar`` reads nothing have
a ``smooth`` far below the weakest noise the network is trained on, while a quantised scan's is
above it (``python -m benchmarks.bench_scans_gt``, its noise-estimate rows). So on a mesh with a
boundary, where ``smooth`` reads at least :data:`TERRACE_SMOOTH` mean edge lengths and
``planar`` nothing, the zero is taken for terraces and ``smooth`` is the estimate. Closed meshes
keep the smaller estimate: coarse clean CAD (a cone of 16 sections, every vertex on a crease)
reads as much ``smooth`` as a scan (``clean.json``).
"""

from __future__ import annotations

import numpy as np

from jaxdenoise import facet_graph, mesh
from jaxdenoise.options import NOISE_BOUND

# The median of each measure over sigma on a flat, regular grid with Gaussian noise along the
# normal (tests/test_noise_level.py measures it again).
SMOOTH_PER_SIGMA = 0.91
PLANAR_PER_SIGMA = 0.29
# The planar measure's quantile over the faces: a low one, so that a part whose faces are half
# coplanar with a neighbour and half not (a cone's base and side) reads as clean.
PLANAR_QUANTILE = 0.25
# The terrace rule (module docstring), in mean edge lengths: the weakest training noise (n1), and
# what counts as a planar reading of nothing.
TERRACE_SMOOTH = 0.1
PLANAR_NOTHING = 1e-3


def _vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals ``[n_vertex, 3]``; zero where a vertex has no area."""
    corners = vertices[faces]
    cross = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    summed = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(summed, faces[:, k], cross)
    length = np.linalg.norm(summed, axis=1, keepdims=True)
    return np.divide(summed, length, out=np.zeros_like(summed), where=length > 0)


def _neighbour_mean(values: np.ndarray, edges: np.ndarray, n_vertex: int) -> tuple[np.ndarray, np.ndarray]:
    """The mean of ``values`` over each vertex's edge neighbours, and how many there are."""
    count = np.bincount(edges.reshape(-1), minlength=n_vertex).astype(np.float64)
    values = values.reshape(n_vertex, -1)
    summed = np.stack([np.bincount(edges[:, 0], values[edges[:, 1], k], n_vertex)
                       + np.bincount(edges[:, 1], values[edges[:, 0], k], n_vertex) for k in range(values.shape[1])],
                      axis=1)
    return summed / np.maximum(count, 1.0)[:, None], count


def smooth_sigma(vertices: np.ndarray, faces: np.ndarray) -> float:
    """The ``smooth`` estimate of the noise's standard deviation (the module docstring), in the
    mesh's units; vertices on no edge do not count."""
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces)
    edges = mesh.unique_edges(faces)
    edges = edges[edges[:, 0] != edges[:, 1]]
    n = len(vertices)
    mean, count = _neighbour_mean(vertices, edges, n)
    laplacian = np.einsum("ij,ij->i", vertices - mean, _vertex_normals(vertices, faces))
    second = laplacian - _neighbour_mean(laplacian, edges, n)[0][:, 0]
    used = count > 0
    if not used.any():
        return 0.0
    return float(np.median(np.abs(second[used]))) / SMOOTH_PER_SIGMA


def planar_sigma(vertices: np.ndarray, faces: np.ndarray) -> float:
    """The ``planar`` estimate of the noise's standard deviation (the module docstring), in the
    mesh's units; faces without an edge neighbour or without a normal do not count."""
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces)
    normals = mesh.face_normals_and_areas(vertices, faces)[0]
    pairs = facet_graph.without_self_loops(facet_graph.facet_graph(faces, kind="dual"))
    s, r = pairs.senders.astype(np.int64), pairs.receivers.astype(np.int64)
    angles = np.radians(mesh.normal_angles(normals[s], normals[r]))  # a zero normal gives 90 degrees
    nearest = np.full(len(faces), np.inf)
    np.minimum.at(nearest, r, angles)
    counted = np.isfinite(nearest) & np.any(normals != 0, axis=1)
    if not counted.any():
        return 0.0
    value = np.quantile(nearest[counted], PLANAR_QUANTILE)
    return float(value) * mesh.mean_edge_length(vertices, faces) / PLANAR_PER_SIGMA


def noise_sigma(vertices: np.ndarray, faces: np.ndarray, open_mesh: bool | None = None) -> float:
    """The estimated standard deviation of the input's noise along its normals, in the mesh's
    units: the smaller of :func:`smooth_sigma` and :func:`planar_sigma`, except on the terraces
    of a quantised depth map (the module docstring), where it is :func:`smooth_sigma`.
    ``open_mesh``: whether the mesh has a boundary, for the terrace rule (default: whether
    ``faces`` have one); a patch passes its whole mesh's, as its own outline is not a boundary."""
    smooth, planar = smooth_sigma(vertices, faces), planar_sigma(vertices, faces)
    edge = mesh.mean_edge_length(np.asarray(vertices, dtype=np.float64), np.asarray(faces))
    open_mesh = bool(mesh.border_faces(faces).any()) if open_mesh is None else open_mesh
    if planar < PLANAR_NOTHING * edge and smooth >= TERRACE_SMOOTH * edge and open_mesh:
        return smooth
    return min(smooth, planar)


# UNetConfig.noise_channel's input: the estimate in mean edge lengths over this unit (n2's 0.2,
# so the paper's levels read about 0.45 / 0.85 / 1.2), capped where an estimate is no longer
# a noise level at all.
NOISE_CHANNEL_UNIT = 0.2
NOISE_CHANNEL_CAP = 5.0


def noise_channel(vertices: np.ndarray, faces: np.ndarray, sigma: float | None = None,
                  open_mesh: bool | None = None) -> float:
    """The network's noise input (:attr:`jaxdenoise.unet.UNetConfig.noise_channel`): :func:`noise_sigma`
    (``sigma``, where the caller has it; ``open_mesh`` as there) in mean edge lengths over
    :data:`NOISE_CHANNEL_UNIT`, at most :data:`NOISE_CHANNEL_CAP`. Scale-free, so a mesh reads
    the same in any units."""
    vertices = np.asarray(vertices, dtype=np.float64)
    edge = mesh.mean_edge_length(vertices, np.asarray(faces))
    sigma = noise_sigma(vertices, faces, open_mesh) if sigma is None else sigma
    if not edge > 0:
        return 0.0
    return float(min(sigma / edge / NOISE_CHANNEL_UNIT, NOISE_CHANNEL_CAP))


def bound_displacement(start: np.ndarray, faces: np.ndarray, moved: np.ndarray, bound: float = NOISE_BOUND,
                       sigma: float | None = None) -> np.ndarray:
    """``moved [n_vertex, 3]`` with each vertex's displacement from ``start`` shortened to at most
    ``bound x`` :func:`noise_sigma` of the mesh ``(start, faces)`` (``sigma``, where the caller
    computed it already); the inputs are not modified."""
    start = np.asarray(start, dtype=np.float64)
    moved = np.asarray(moved, dtype=np.float64)
    limit = bound * (noise_sigma(start, faces) if sigma is None else sigma)
    displacement = moved - start
    length = np.linalg.norm(displacement, axis=1, keepdims=True)
    scale = np.divide(limit, length, out=np.ones_like(length), where=length > limit)
    return start + displacement * scale
