"""Degenerate, non-manifold and tiny input (issue 24): a sane result or an unchanged mesh, never damage.

Sane means: finite, the caller's faces in the caller's order, the same vertex count, no spike (no
vertex moves much more than on the same mesh without the defect) and no flipped face.
"""

import warnings

import jax
import numpy as np
import pytest
import trimesh

import jaxdenoise
from jaxdenoise import mesh as jm
from jaxdenoise import vertex_update as vu
from jaxdenoise import weights

TINY = jaxdenoise.UNetConfig(m=4, widths=(8, 16, 16), head_width=32)


@pytest.fixture(scope="module")
def tiny_params():
    return jaxdenoise.init_params(jax.random.key(0), TINY)


@pytest.fixture(scope="module")
def bundled():
    model = weights.bundled_model()
    if model is None:
        pytest.skip("this checkout ships no weights (jaxdenoise/weights/model.msgpack)")
    return model


def noisy_sphere(subdivisions=3, sigma=0.005, seed=0):
    sphere = trimesh.creation.icosphere(subdivisions)
    rng = np.random.default_rng(seed)
    return sphere.vertices + sigma * rng.normal(size=sphere.vertices.shape), np.asarray(sphere.faces)


def diagonal(vertices, faces):
    used = vertices[np.unique(faces)]
    return float(np.linalg.norm(used.max(axis=0) - used.min(axis=0)))


def flips(before, after, faces):
    """Faces whose normal turned by more than 90 degrees. Faces with no normal are left out, and
    so are faces of no area in ``before`` (a sliver whose corner lies on its opposite edge), whose
    normal is rounding error: its turn changes no surface."""
    n0, a0 = jm.face_normals_and_areas(before, faces)
    n1, _ = jm.face_normals_and_areas(after, faces)
    has = (np.linalg.norm(n0, axis=1) > 0) & (np.linalg.norm(n1, axis=1) > 0) & (a0 > 1e-9 * a0.mean())
    return int((np.einsum("ij,ij->i", n0, n1)[has] < 0).sum())


# Each defect added to a noisy sphere: (vertices, faces) -> (vertices, faces), the sphere's own
# vertices and faces first.
def repeated_index(v, f):
    return v, np.vstack([f, [[0, 0, 1], [5, 5, 9], [7, 8, 8]]])


def zero_area(v, f):
    v = v.copy()
    v[f[3, 2]] = v[f[3, :2]].mean(axis=0)  # a corner on the opposite edge: a sliver of zero area
    return v, f


def duplicated_faces(v, f):
    return v, np.vstack([f, f[:100], f[100:150, ::-1]])


def fin(v, f):
    a, b = f[0, :2]
    tip = 1.5 * v[[a, b]].mean(axis=0)
    return np.vstack([v, tip]), np.vstack([f, [[a, b, len(v)]]])


def isolated_triangle(v, f):
    return np.vstack([v, [[3.0, 0, 0], [3.0, 1, 0], [3.0, 0, 1]]]), np.vstack([f, [[len(v), len(v) + 1, len(v) + 2]]])


def touching_sphere(v, f):
    """A second sphere touching the first at one vertex: a non-manifold vertex."""
    top = int(np.argmax(v[:, 2]))
    other = 2 * v[top] - v  # point reflection through the shared vertex
    keep = np.delete(np.arange(len(v)), top)
    index = np.empty(len(v), dtype=np.int64)
    index[keep] = len(v) + np.arange(len(keep))
    index[top] = top
    return np.vstack([v, other[keep]]), np.vstack([f, index[f][:, ::-1]])


DEFECTS = [repeated_index, zero_area, duplicated_faces, fin, isolated_triangle, touching_sphere]


@pytest.fixture(scope="module")
def plain_move(bundled):
    v, f = noisy_sphere()
    out = jaxdenoise.denoise(trimesh.Trimesh(v, f, process=False))
    return float(np.linalg.norm(out.vertices - v, axis=1).max() / diagonal(v, f))


@pytest.mark.parametrize("defect", DEFECTS, ids=lambda d: d.__name__)
def test_defects_give_a_sane_result_with_the_bundled_model(defect, bundled, plain_move):
    vertices, faces = defect(*noisy_sphere())
    m = trimesh.Trimesh(vertices, faces, process=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", jm.MeshWarning)  # the isolated triangle warns
        out = jaxdenoise.denoise(m)
    np.testing.assert_array_equal(out.faces, faces)
    assert out.vertices.shape == vertices.shape and np.isfinite(out.vertices).all()
    moved = np.linalg.norm(out.vertices - vertices, axis=1) / diagonal(vertices, faces)
    # No spike: on the plain sphere the largest move is plain_move (a fraction of a percent).
    assert moved.max() <= 1.5 * plain_move + 1e-3, (moved.max(), plain_move, int(np.argmax(moved)))
    assert flips(vertices, np.asarray(out.vertices), faces) == 0
    assert diagonal(out.vertices, faces) == pytest.approx(diagonal(vertices, faces), rel=0.01)


def test_a_fin_keeps_its_plane_and_its_tip(bundled):
    vertices, faces = fin(*noisy_sphere())
    out = np.asarray(jaxdenoise.denoise(trimesh.Trimesh(vertices, faces, process=False)).vertices)
    tip = len(vertices) - 1
    before, _ = jm.face_normals_and_areas(vertices, faces[-1:])
    after, _ = jm.face_normals_and_areas(out, faces[-1:])
    assert np.degrees(np.arccos(np.clip(before[0] @ after[0], -1, 1))) < 2.0
    assert np.linalg.norm(out[tip] - vertices[tip]) < 0.01 * diagonal(vertices, faces)


def test_an_isolated_triangle_and_unused_vertices_come_back_exactly(tiny_params):
    vertices, faces = isolated_triangle(*noisy_sphere(2))
    vertices = np.vstack([vertices, [[np.nan, 0, 0], [7.0, 7.0, 7.0]]])  # two vertices no face uses
    with pytest.warns(jm.MeshWarning, match="1 of 321 faces"):
        out = jaxdenoise.denoise(trimesh.Trimesh(vertices, faces, process=False), tiny_params, TINY)
    np.testing.assert_array_equal(out.vertices[-5:], vertices[-5:])  # bit for bit, NaN included
    assert not np.allclose(out.vertices[:-5], vertices[:-5])  # the sphere itself was denoised


@pytest.mark.parametrize("make", [
    lambda: trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], process=False),
    lambda: trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1]],
                            [[0, 1, 2], [1, 0, 3], [0, 1, 4]], process=False),  # three faces on one edge
    lambda: trimesh.creation.box(),
    lambda: trimesh.creation.icosphere(0),
    lambda: trimesh.creation.cylinder(radius=1.0, height=2.0, sections=8),
    lambda: trimesh.Trimesh(trimesh.creation.icosphere(3).vertices, trimesh.creation.icosphere(3).faces[:63], process=False),
], ids=["triangle", "three_on_an_edge", "box", "icosahedron", "cylinder8", "patch63"])
def test_meshes_too_small_for_the_network_come_back_unchanged_with_a_warning(make, tiny_params):
    m = make()
    vertices, faces = np.array(m.vertices), np.array(m.faces)
    with pytest.warns(jaxdenoise.MeshWarning, match="returned unchanged"):
        out = jaxdenoise.denoise(m, tiny_params, TINY)
    assert out is not m
    np.testing.assert_array_equal(out.vertices, vertices)
    np.testing.assert_array_equal(out.faces, faces)
    np.testing.assert_array_equal(m.vertices, vertices)


def test_the_smallest_mesh_the_network_takes_is_denoised_without_a_warning(tiny_params):
    sphere = trimesh.creation.icosphere(3)
    m = trimesh.Trimesh(sphere.vertices, sphere.faces[: jm.MIN_COMPONENT_FACES], process=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error", jm.MeshWarning)
        out = jaxdenoise.denoise(m, tiny_params, TINY)
    assert np.isfinite(out.vertices).all()


def test_a_mesh_of_only_degenerate_faces_comes_back_unchanged(tiny_params):
    v = np.c_[np.arange(100.0), np.zeros(100), np.zeros(100)]  # collinear: every face has zero area
    f = np.c_[np.arange(98), np.arange(1, 99), np.arange(2, 100)]
    with pytest.warns(jm.MeshWarning, match="0 usable faces"):
        out = jaxdenoise.denoise(trimesh.Trimesh(v, f, process=False), tiny_params, TINY)
    np.testing.assert_array_equal(out.vertices, v)


# The vertex update alone: faces that take no part change nothing, held faces keep their plane.

def _wild(n, seed=1):
    normals = np.random.default_rng(seed).normal(size=(n, 3))
    return normals / np.linalg.norm(normals, axis=1, keepdims=True)


@pytest.mark.parametrize("defect", [repeated_index, zero_area, duplicated_faces], ids=lambda d: d.__name__)
def test_faces_without_a_normal_or_repeated_take_no_part_in_the_vertex_update(defect):
    vertices, faces = noisy_sphere(2)
    clean_normals = jm.face_normals_and_areas(trimesh.creation.icosphere(2).vertices, faces)[0]
    v, f = defect(vertices, faces)
    keep = ~(jm.degenerate_faces(v, f) | jm.repeated_faces(f))
    normals = np.vstack([clean_normals, _wild(len(f) - len(faces))])
    normals[~keep] = _wild(int((~keep).sum()), seed=2)  # whatever they are told, they pull nothing
    with_defect = vu.update_vertices(v, f, normals, iterations=10)
    without = vu.update_vertices(v, f[keep], normals[keep], iterations=10)
    np.testing.assert_allclose(with_defect, without, atol=1e-6)


def test_a_face_on_a_crowded_edge_keeps_its_plane_whatever_its_target():
    vertices, faces = fin(*noisy_sphere(2))
    normals = jm.face_normals_and_areas(vertices, faces)[0]
    normals[-1] = [0.0, 0.0, 1.0] if abs(normals[-1][2]) < 0.5 else [1.0, 0.0, 0.0]  # far from its own
    out = vu.update_vertices(vertices, faces, normals, iterations=30)
    own, _ = jm.face_normals_and_areas(vertices, faces[-1:])
    # The tip, on the fin alone, stays in the fin's plane.
    assert abs((out[-1] - vertices[-1]) @ own[0]) < 1e-5


def test_update_roles_names_each_kind_of_face():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [2, 0, 0]], dtype=float)
    f = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4],  # three faces on edge 0-1
                  [2, 1, 0],  # a copy of face 0, reversed
                  [0, 0, 4],  # a repeated index
                  [0, 1, 5]])  # zero area: 5 lies on the line through 0 and 1
    active, held = jm.update_roles(v, f)
    np.testing.assert_array_equal(active, [True, True, True, False, False, False])
    np.testing.assert_array_equal(held, [True, True, True, False, False, False])
    # Two faces on the edge: a manifold edge, nothing held.
    assert not jm.update_roles(v, f[:2])[1].any()


def test_small_components_are_found_through_shared_vertices():
    big = trimesh.creation.icosphere(2)  # 320 faces
    small = trimesh.creation.icosphere(0)  # 20 faces
    small.apply_translation([5, 0, 0])
    both = trimesh.util.concatenate([big, small])
    f = np.asarray(both.faces)
    still = jm.small_component_vertices(len(both.vertices) + 1, f, np.ones(len(f), dtype=bool))
    assert not still[: len(big.vertices)].any()
    assert still[len(big.vertices):].all()  # the icosahedron and the unused last vertex
