"""Error measures between a denoised mesh and its ground truth (numpy and scipy, no JAX).

Every function takes meshes as ``trimesh.Trimesh`` or as ``(vertices [n, 3], faces [m, 3])``
pairs. Distances are exact point-to-triangle distances, found without a BVH: a k-d tree over
points sampled densely on every triangle proposes candidate faces, the exact distance to those is
computed in one vectorised pass, and a point is re-examined against every face that could still be
nearer (a bound from the sampling density) until the answer is provably the nearest.

Distances are divided by the ground truth's bounding-box diagonal, so they compare across meshes.
"""

from __future__ import annotations

import numpy as np
import scipy.spatial
import trimesh

from jaxdenoise.mesh import MeshError, face_normals_and_areas, normal_angles


def as_arrays(mesh) -> tuple[np.ndarray, np.ndarray]:
    """``(vertices [n, 3] float64, faces [m, 3] int64)`` of a Trimesh or a (vertices, faces) pair."""
    if isinstance(mesh, trimesh.Trimesh):
        return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)
    vertices, faces = mesh
    return np.asarray(vertices, dtype=np.float64), np.asarray(faces, dtype=np.int64)


def bounding_box_diagonal(mesh) -> float:
    """Length of the diagonal of the axis-aligned box around the vertices that faces use."""
    vertices, faces = as_arrays(mesh)
    used = vertices[np.unique(faces)]
    return float(np.linalg.norm(used.max(axis=0) - used.min(axis=0)))


# --------------------------------------------------------------------------- angular error


def angular_errors(result, truth) -> np.ndarray:
    """``[n_face]`` angle in degrees between each face's normal in ``result`` and in ``truth``.

    Both meshes must have the same faces in the same order (only the vertex positions differ).
    A degenerate face (zero normal) in either mesh counts as 90 degrees.
    """
    result_vertices, result_faces = as_arrays(result)
    truth_vertices, truth_faces = as_arrays(truth)
    if result_faces.shape != truth_faces.shape or not np.array_equal(result_faces, truth_faces):
        raise MeshError(
            "angular error compares normals face by face: the meshes must have the same faces in the same "
            f"order (got {len(result_faces)} and {len(truth_faces)} faces"
            + (", with different vertex indices)" if result_faces.shape == truth_faces.shape else ")")
        )
    return angular_errors_of_normals(
        face_normals_and_areas(result_vertices, result_faces)[0],
        face_normals_and_areas(truth_vertices, truth_faces)[0],
    )


def angular_errors_of_normals(normals: np.ndarray, truth_normals: np.ndarray) -> np.ndarray:
    """``[n]`` angle in degrees between matching rows of two ``[n, 3]`` arrays of unit normals
    (:func:`jaxdenoise.mesh.normal_angles`: a zero normal gives 90 degrees)."""
    return normal_angles(normals, truth_normals)


def crease_angles(normals: np.ndarray, senders: np.ndarray, receivers: np.ndarray) -> np.ndarray:
    """``[n]`` per face, the largest angle in degrees between its normal and that of a neighbour
    (edges ``senders -> receivers`` of a facet graph); 0 for a face with no neighbour. Edges that
    touch a zero (degenerate) normal count as 0. Faces above about 20 degrees lie at sharp
    features, where denoisers differ most."""
    normals = np.asarray(normals)
    defined = np.linalg.norm(normals, axis=1) > 0
    real = defined[senders] & defined[receivers]
    angles = np.where(real, angular_errors_of_normals(normals[senders], normals[receivers]), 0.0)
    out = np.zeros(len(normals))
    np.maximum.at(out, receivers, angles)
    return out


def mean_angular_error(result, truth) -> float:
    """Mean over faces of :func:`angular_errors`, in degrees (the paper's main measure)."""
    return float(angular_errors(result, truth).mean())


# --------------------------------------------------------------------------- point to triangle


def closest_points_on_triangles(points: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """``[n, 3]`` closest point to ``points[i]`` on triangle ``(a[i], b[i], c[i])``; all ``[n, 3]``.

    The Voronoi-region test of Ericson, Real-Time Collision Detection 5.1.5, vectorised: each point
    is assigned to the vertex, edge or interior region of its triangle that contains its projection.
    Degenerate triangles fall back to the nearest point of their edges.
    """
    ab, ac, ap = b - a, c - a, points - a
    d1, d2 = _dot(ab, ap), _dot(ac, ap)
    bp = points - b
    d3, d4 = _dot(ab, bp), _dot(ac, bp)
    cp = points - c
    d5, d6 = _dot(ab, cp), _dot(ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2

    # Interior first; the regions below overwrite it where they apply, in reverse priority.
    denominator = va + vb + vc
    safe = np.where(denominator != 0, denominator, 1.0)
    v, w = vb / safe, vc / safe
    closest = a + v[:, None] * ab + w[:, None] * ac

    def put(mask, value):
        closest[mask] = value[mask]

    # Ericson tests A, B, AB, C, AC, BC in that order; writing in reverse lets the first win.
    mask = (va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0)
    t = _safe_ratio(d4 - d3, (d4 - d3) + (d5 - d6))
    put(mask, b + t[:, None] * (c - b))
    mask = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
    t = _safe_ratio(d2, d2 - d6)
    put(mask, a + t[:, None] * ac)
    put((d6 >= 0) & (d5 <= d6), c)
    mask = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
    t = _safe_ratio(d1, d1 - d3)
    put(mask, a + t[:, None] * ab)
    put((d3 >= 0) & (d4 <= d3), b)
    put((d1 <= 0) & (d2 <= 0), a)

    degenerate = denominator == 0
    if degenerate.any():
        # A zero-area triangle is a segment (or a point): take the nearest of its three edges.
        p, ta, tb, tc = points[degenerate], a[degenerate], b[degenerate], c[degenerate]
        candidates = np.stack([_closest_on_segment(p, ta, tb), _closest_on_segment(p, tb, tc), _closest_on_segment(p, tc, ta)])
        best = np.argmin(np.linalg.norm(candidates - p[None], axis=2), axis=0)
        closest[degenerate] = candidates[best, np.arange(len(p))]
    return closest


def _dot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.einsum("ij,ij->i", x, y)


def _safe_ratio(numerator: np.ndarray, denominator: np.ndarray) -> np.ndarray:
    return np.clip(numerator / np.where(denominator != 0, denominator, 1.0), 0.0, 1.0)


def _closest_on_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    t = _safe_ratio(_dot(p - a, ab), _dot(ab, ab))
    return a + t[:, None] * ab


def point_triangle_distances(points: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """``[n]`` exact distance from ``points[i]`` to triangle ``(a[i], b[i], c[i])``."""
    return np.linalg.norm(points - closest_points_on_triangles(points, a, b, c), axis=1)


class SurfaceIndex:
    """Exact nearest-point queries against one triangle mesh.

    Each face is covered by a barycentric grid of samples fine enough that every point of the face
    lies within ``self.cover`` of one of that face's samples. Then for a query point p and any face
    f, ``dist(p, f) >= dist(p, nearest sample of f) - cover``, which bounds what a face not yet
    examined could offer.
    """

    def __init__(self, mesh, samples_per_face: float = 10.0, k: int = 16):
        vertices, faces = as_arrays(mesh)
        if len(faces) == 0:
            raise MeshError("cannot measure distances to a mesh with no faces")
        self.corners = vertices[faces]  # [n_face, 3, 3]
        self.k = k
        edges = np.linalg.norm(self.corners - np.roll(self.corners, 1, axis=1), axis=2)  # [n_face, 3]
        longest = edges.max(axis=1)
        # A grid of m segments per side has (m+1)(m+2)/2 points and cuts the face into triangles
        # with longest edge longest / m; every point of a triangle lies within (longest edge) / sqrt(3)
        # of one of its corners (the circumradius bound of the equilateral case; obtuse triangles
        # do better). The spacing is set so that a typical face gets about samples_per_face
        # points; long faces get more.
        spacing = max(float(np.median(longest)) / max(np.sqrt(2 * samples_per_face) - 1, 1.0), 1e-300)
        m = np.clip(np.ceil(longest / spacing), 1, 64).astype(np.int64)
        points, owners = [], []
        for level in np.unique(m):
            chosen = np.flatnonzero(m == level)
            i, j = np.meshgrid(np.arange(level + 1), np.arange(level + 1), indexing="ij")
            keep = i + j <= level
            weights = np.stack([level - i[keep] - j[keep], i[keep], j[keep]], axis=1) / level  # [s, 3]
            points.append(np.einsum("sk,fkd->fsd", weights, self.corners[chosen]).reshape(-1, 3))
            owners.append(np.repeat(chosen, len(weights)))
        self.samples = np.concatenate(points)
        self.owner = np.concatenate(owners)
        self.cover = float((longest / m).max() / np.sqrt(3.0)) * (1 + 1e-9)
        self.tree = scipy.spatial.cKDTree(self.samples)

    def _exact(self, points: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c = self.corners[faces]
        closest = closest_points_on_triangles(points, c[:, 0], c[:, 1], c[:, 2])
        return np.linalg.norm(points - closest, axis=1), closest

    def _candidates(self, points: np.ndarray, k: int):
        """Exact nearest among the faces owning the ``k`` nearest samples, and whether it is settled."""
        n = len(points)
        k = min(k, len(self.samples))
        sample_distance, sample_index = self.tree.query(points, k=k, workers=-1)
        candidates = np.sort(self.owner[sample_index.reshape(n, k)], axis=1)  # [n, k]
        # Neighbouring samples mostly share faces: test each distinct (point, face) pair once.
        distinct = np.ones((n, k), dtype=bool)
        distinct[:, 1:] = candidates[:, 1:] != candidates[:, :-1]
        rows, columns = np.nonzero(distinct)
        d, cl = self._exact(points[rows], candidates[rows, columns])
        flat_distance = np.full((n, k), np.inf)
        flat_distance[rows, columns] = d
        best = np.argmin(flat_distance, axis=1)
        where = np.full((n, k), -1, dtype=np.int64)
        where[rows, columns] = np.arange(len(rows))
        all_rows = np.arange(n)
        pick = where[all_rows, best]
        distance = d[pick]
        # Any face not among the candidates has every sample at least the k-th sample distance
        # away, so it is at least (k-th distance - cover) away: settled where that is no nearer.
        settled = (sample_distance.reshape(n, k)[:, -1] - self.cover >= distance) | (k == len(self.samples))
        return distance, candidates[all_rows, best], cl[pick], settled

    def query(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Nearest surface point of each of ``points [n, 3]``.

        Returns ``(distance [n], face [n] int64, closest point [n, 3])``, exact to rounding.
        """
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        distance, face, closest, settled = self._candidates(points, self.k)
        unsettled = np.flatnonzero(~settled)
        # Points far from the surface (relative to the sampling) need more candidates: widen k
        # once, then take every face with a sample close enough to hold a nearer point.
        if len(unsettled):
            d, f, cl, ok = self._candidates(points[unsettled], 4 * self.k)
            distance[unsettled], face[unsettled], closest[unsettled] = d, f, cl
            unsettled = unsettled[~ok]
        if len(unsettled):
            radius = distance[unsettled] + self.cover
            neighbours = self.tree.query_ball_point(points[unsettled], r=radius, workers=-1)
            counts = np.array([len(x) for x in neighbours])
            owners = self.owner[np.concatenate(neighbours).astype(np.int64)]
            which = np.repeat(np.arange(len(unsettled)), counts)
            pairs = np.unique(np.stack([which, owners], axis=1), axis=0)
            d, cl = self._exact(points[unsettled[pairs[:, 0]]], pairs[:, 1])
            order = np.lexsort((d, pairs[:, 0]))
            first = order[np.r_[True, pairs[order[1:], 0] != pairs[order[:-1], 0]]]
            target = unsettled[pairs[first, 0]]
            better = d[first] < distance[target]
            distance[target[better]] = d[first][better]
            face[target[better]] = pairs[first, 1][better]
            closest[target[better]] = cl[first][better]
        return distance, face, closest


def point_to_surface_distances(points: np.ndarray, mesh) -> np.ndarray:
    """``[n]`` exact distance from each of ``points [n, 3]`` to the surface of ``mesh``."""
    return SurfaceIndex(mesh).query(points)[0]


def vertex_distance(result, truth, normalise: bool = True) -> float:
    """Mean distance from each vertex of ``result`` used by a face to the surface of ``truth``.

    Divided by the bounding-box diagonal of ``truth`` when ``normalise`` (the default).
    """
    vertices, faces = as_arrays(result)
    distances = point_to_surface_distances(vertices[np.unique(faces)], truth)
    return float(distances.mean() / (bounding_box_diagonal(truth) if normalise else 1.0))


def sample_surface(mesh, n: int, seed: int = 0) -> np.ndarray:
    """``[n, 3]`` points drawn uniformly by area on the surface, reproducibly from ``seed``."""
    vertices, faces = as_arrays(mesh)
    _, areas = face_normals_and_areas(vertices, faces)
    rng = np.random.default_rng(seed)
    chosen = rng.choice(len(faces), size=n, p=areas / areas.sum())
    u, v = rng.random(n), rng.random(n)
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    corners = vertices[faces[chosen]]
    return corners[:, 0] + u[:, None] * (corners[:, 1] - corners[:, 0]) + v[:, None] * (corners[:, 2] - corners[:, 0])


def surface_distances(result, truth, n_samples: int = 100_000, seed: int = 0) -> dict[str, float]:
    """Two-sided distances between surfaces, from ``n_samples`` seeded samples on each.

    Samples of each surface are measured exactly against the other surface (point-to-triangle,
    not point-to-sample). Returns, divided by the bounding-box diagonal of ``truth``:
    ``chamfer`` = (mean result->truth + mean truth->result) / 2, ``hausdorff`` = the larger of the
    two maxima, and the four one-sided values ``result_to_truth_mean`` and so on.
    """
    scale = bounding_box_diagonal(truth)
    forward = point_to_surface_distances(sample_surface(result, n_samples, seed), truth) / scale
    backward = point_to_surface_distances(sample_surface(truth, n_samples, seed + 1), result) / scale
    return {
        "chamfer": float(0.5 * (forward.mean() + backward.mean())),
        "hausdorff": float(max(forward.max(), backward.max())),
        "result_to_truth_mean": float(forward.mean()),
        "truth_to_result_mean": float(backward.mean()),
        "result_to_truth_max": float(forward.max()),
        "truth_to_result_max": float(backward.max()),
    }


def chamfer_distance(result, truth, n_samples: int = 100_000, seed: int = 0) -> float:
    """Two-sided mean surface distance (see :func:`surface_distances`)."""
    return surface_distances(result, truth, n_samples, seed)["chamfer"]


def hausdorff_distance(result, truth, n_samples: int = 100_000, seed: int = 0) -> float:
    """Two-sided maximum surface distance on samples (see :func:`surface_distances`)."""
    return surface_distances(result, truth, n_samples, seed)["hausdorff"]


def evaluate(result, truth, distances: bool = True) -> dict[str, float]:
    """The benchmark's measures: ``angular_error`` (degrees) and ``vertex_distance`` (diagonals)."""
    out = {"angular_error": mean_angular_error(result, truth)}
    if distances:
        out["vertex_distance"] = vertex_distance(result, truth)
    return out
