"""Seeded noise models (numpy only): each returns a new mesh with the same faces and vertex order.

Noise strengths are multiples of the mesh's mean edge length l_e, the convention of the CNR
dataset (Wang et al. 2016): levels ``n1``, ``n2``, ``n3`` are Gaussian displacements along the
vertex normal with standard deviation 0.1, 0.2 and 0.3 l_e. That is the noise measured on every
real noisy/original pair in ``shared/meshes`` (displacements parallel to the vertex normals).

The ``"smooth"`` kind is low-frequency noise instead: the same standard deviation along the
normal, but neighbouring vertices move together, in bumps several edges wide. That is the kind of
error the multi-scale vertex update (paper 6.5) is for: the artifacts of a Poisson reconstruction
span many triangles, and a one-ring update corrects them slowly.

Vertex normals are area-weighted means of the adjacent face normals of the clean mesh; a vertex
no face uses does not move.
"""

from __future__ import annotations

import numpy as np
import trimesh

from jaxdenoise.mesh import mean_edge_length, unique_edges

#: Standard deviation over mean edge length of each CNR noise level.
LEVELS = {"n1": 0.1, "n2": 0.2, "n3": 0.3}

#: The noise models :func:`add_noise` knows.
KINDS = ("normal", "isotropic", "impulsive", "smooth")


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """``[n_vertex, 3]`` unit area-weighted vertex normals (zero where no face uses the vertex)."""
    corners = vertices[faces]
    weighted = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])  # 2 x area x normal
    summed = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(summed, faces[:, k], weighted)
    length = np.linalg.norm(summed, axis=1, keepdims=True)
    return np.divide(summed, length, out=np.zeros_like(summed), where=length > 0)


def _smoothed_field(faces: np.ndarray, n_vertex: int, used: np.ndarray, passes: int, rng) -> np.ndarray:
    """``[n_vertex]`` zero-mean, unit-variance scalar field on the used vertices: white noise
    averaged ``passes`` times over each vertex's one ring (itself included), so its correlation
    length grows like sqrt(passes) edges."""
    edges = unique_edges(faces)
    rows = np.concatenate([edges, edges[:, ::-1]])  # each undirected edge once per direction
    count = np.bincount(rows[:, 0], minlength=n_vertex) + 1.0
    field = rng.normal(0.0, 1.0, size=n_vertex)
    field[~used] = 0.0
    for _ in range(passes):
        field = (field + np.bincount(rows[:, 0], weights=field[rows[:, 1]], minlength=n_vertex)) / count
    values = field[used]
    spread = values.std()
    field[used] = (values - values.mean()) / spread if spread > 0 else 0.0
    return field


def level_strength(level: str | float) -> float:
    """The standard deviation over mean edge length of a level name (``"n2"``) or a number."""
    if isinstance(level, str):
        if level not in LEVELS:
            raise ValueError(f"unknown noise level {level!r}; expected one of {', '.join(LEVELS)} or a number")
        return LEVELS[level]
    return float(level)


def displacements(
    vertices: np.ndarray,
    faces: np.ndarray,
    strength: float,
    kind: str = "normal",
    rng: np.random.Generator | int | None = 0,
    fraction: float = 0.1,
    smoothing: int = 20,
) -> np.ndarray:
    """``[n_vertex, 3]`` displacement of each vertex under a noise model.

    Args:
      vertices: ``[n_vertex, 3]`` clean positions.
      faces: ``[n_face, 3]`` vertex indices.
      strength: standard deviation over the mean edge length l_e.
      kind: ``"normal"``: N(0, (strength l_e)^2) along the vertex normal (the CNR model);
        ``"isotropic"``: N(0, (strength l_e)^2 I_3) in space (each coordinate has that standard
        deviation); ``"impulsive"``: a random ``fraction`` of the vertices moves along its normal by
        N(0, (strength l_e)^2), the rest stays (use a large strength, e.g. 1.0, for outliers);
        ``"smooth"``: low-frequency displacements along the vertex normal, with standard deviation
        exactly strength l_e over the used vertices and neighbours moving together (see
        ``smoothing``).
      rng: a ``numpy.random.Generator`` or a seed.
      fraction: the share of vertices moved by impulsive noise.
      smoothing: for smooth noise, how many times white noise is averaged over one-rings; bumps
        are about sqrt(smoothing) edges wide (20: 4-5 edges).
    """
    if kind not in KINDS:
        raise ValueError(f"unknown noise kind {kind!r}; expected one of {', '.join(KINDS)}")
    if kind == "smooth" and (not isinstance(smoothing, (int, np.integer)) or smoothing < 1):
        raise ValueError(f"smoothing must be a positive integer number of passes, got {smoothing!r}")
    rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    sigma = strength * mean_edge_length(vertices, faces)
    used = np.zeros(len(vertices), dtype=bool)
    used[faces.reshape(-1)] = True
    if kind == "isotropic":
        offset = rng.normal(0.0, sigma, size=vertices.shape)
    elif kind == "smooth":
        field = _smoothed_field(faces, len(vertices), used, smoothing, rng)
        offset = sigma * field[:, None] * vertex_normals(vertices, faces)
    else:
        offset = rng.normal(0.0, sigma, size=(len(vertices), 1)) * vertex_normals(vertices, faces)
        if kind == "impulsive":
            if not 0.0 <= fraction <= 1.0:
                raise ValueError(f"fraction must lie in [0, 1], got {fraction}")
            candidates = np.flatnonzero(used)
            moved = rng.choice(candidates, size=int(round(fraction * len(candidates))), replace=False)
            keep = np.ones(len(vertices), dtype=bool)
            keep[moved] = False
            offset[keep] = 0.0
    offset[~used] = 0.0
    return offset


def add_noise(
    mesh,
    level: str | float = "n2",
    kind: str = "normal",
    seed: np.random.Generator | int | None = 0,
    fraction: float = 0.1,
    smoothing: int = 20,
) -> trimesh.Trimesh:
    """A noisy copy of ``mesh`` (a Trimesh or ``(vertices, faces)``); the input is not modified.

    Args:
      level: ``"n1"``, ``"n2"``, ``"n3"`` (0.1, 0.2, 0.3) or any standard deviation over the mean
        edge length.
      kind: ``"normal"`` (default, the CNR model), ``"isotropic"``, ``"impulsive"`` or
        ``"smooth"`` (low-frequency); see :func:`displacements`.
      seed: a seed or a ``numpy.random.Generator``: the same seed gives the same noise.
      fraction: the share of vertices moved by impulsive noise.
      smoothing: for smooth noise, the one-ring averaging passes (bump width).

    Returns a new ``trimesh.Trimesh`` with the same faces and vertex order.
    """
    if isinstance(mesh, trimesh.Trimesh):
        vertices, faces = np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)
    else:
        vertices, faces = (np.asarray(a) for a in mesh)
        vertices, faces = vertices.astype(np.float64), faces.astype(np.int64)
    offset = displacements(vertices, faces, level_strength(level), kind=kind, rng=seed, fraction=fraction, smoothing=smoothing)
    return trimesh.Trimesh(vertices=vertices + offset, faces=faces.copy(), process=False)
