"""Bilateral normal filtering (``jaxdenoise.filtering``): fixed points, creases, noise, inputs."""

import numpy as np
import trimesh

from jaxdenoise import facet_graph, filtering, mesh


def _angles(a, b):
    return mesh.normal_angles(a, b)


def _subdivided_box(times=2):
    box = trimesh.creation.box()
    for _ in range(times):
        box = box.subdivide()
    return np.asarray(box.vertices, dtype=np.float64), np.asarray(box.faces)


def test_a_clean_cube_keeps_its_normals_and_a_spatial_mean_would_round_its_edges():
    vertices, faces = _subdivided_box()
    truth = mesh.face_normals_and_areas(vertices, faces)[0]
    kept = filtering.bilateral_normals(vertices, faces, normal_iterations=10)
    assert _angles(kept, truth).max() < 0.5
    rounded = filtering.bilateral_normals(vertices, faces, sigma_range=100.0, normal_iterations=10)
    assert _angles(rounded, truth).max() > 10.0


def test_filtering_a_noisy_plane_lowers_its_angular_error_and_leaves_the_input_alone():
    n = 20
    x, y = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n), indexing="ij")
    rng = np.random.default_rng(0)
    vertices = np.stack([x.ravel(), y.ravel(), 0.01 * rng.normal(size=n * n)], axis=1)
    index = np.arange(n * n).reshape(n, n)
    a, b, c, d = index[:-1, :-1].ravel(), index[1:, :-1].ravel(), index[1:, 1:].ravel(), index[:-1, 1:].ravel()
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    before = vertices.copy()
    up = np.tile([0.0, 0.0, 1.0], (len(faces), 1))
    noisy = mesh.face_normals_and_areas(vertices, faces)[0]
    filtered = filtering.bilateral_normals(vertices, faces)
    np.testing.assert_array_equal(vertices, before)
    assert _angles(filtered, up).mean() < 0.5 * _angles(noisy, up).mean()
    np.testing.assert_allclose(np.linalg.norm(filtered, axis=1), 1.0, atol=1e-12)
    # More passes smooth more; none gives the input's own normals.
    assert _angles(filtering.bilateral_normals(vertices, faces, normal_iterations=1), up).mean() > _angles(filtered, up).mean()
    np.testing.assert_allclose(filtering.bilateral_normals(vertices, faces, normal_iterations=0), noisy)


def test_a_graph_given_by_the_caller_gives_the_same_result_and_the_scale_does_not_matter():
    vertices, faces = _subdivided_box(1)
    vertices = vertices + 0.01 * np.random.default_rng(1).normal(size=vertices.shape)
    own = filtering.bilateral_normals(vertices, faces)
    given = filtering.bilateral_normals(vertices, faces, graph=facet_graph.facet_graph(faces, kind="extended"))
    np.testing.assert_array_equal(own, given)
    # The spatial weight is relative to the mesh's own spacing.
    np.testing.assert_allclose(filtering.bilateral_normals(7.0 * vertices, faces), own, atol=1e-10)
