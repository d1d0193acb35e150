"""The shortcuts denoise takes for speed compute what the longer way computes: one vertex-update
program for every iteration count, both facet graphs from one sparse product, and the adaptive
refinement that builds them still refusing a broken mesh."""

import jax
import numpy as np
import pytest
import trimesh

from jaxdenoise import facet_graph, mesh, refinement, vertex_update


@pytest.fixture(scope="module")
def noisy_sphere():
    sphere = trimesh.creation.icosphere(subdivisions=3)
    rng = np.random.default_rng(0)
    vertices = sphere.vertices + rng.normal(scale=0.01, size=sphere.vertices.shape)
    return vertices, np.asarray(sphere.faces)


@pytest.mark.parametrize("iterations", [0, 1, 5, 15])
def test_update_with_a_traced_count_matches_the_static_scan(noisy_sphere, iterations):
    vertices, faces = noisy_sphere
    normals = mesh.face_normals_and_areas(trimesh.creation.icosphere(subdivisions=3).vertices, faces)[0]
    got = vertex_update.update_vertices(vertices, faces, normals, iterations=iterations)
    padded_vertices, padded_faces, face_mask = vertex_update.pad_mesh(vertices, faces)
    padded_normals = vertex_update.pad_rows(normals, padded_faces.shape[0])
    static = jax.jit(vertex_update.update_vertices_padded, static_argnames="iterations")
    expected = np.asarray(static(np.float32(padded_vertices), padded_faces, np.float32(padded_normals), face_mask,
                                 iterations=iterations))[: len(vertices)]
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-6)
    if iterations:
        assert np.abs(got - vertices).max() > 1e-4  # it did move the vertices


def test_extended_and_dual_are_the_two_facet_graphs(noisy_sphere):
    faces = noisy_sphere[1]
    extended, dual = facet_graph.extended_and_dual(faces)
    for got, kind in ((extended, "extended"), (dual, "dual")):
        expected = facet_graph.facet_graph(faces, kind)
        np.testing.assert_array_equal(got.senders, expected.senders)
        np.testing.assert_array_equal(got.receivers, expected.receivers)
        assert got.n_node == expected.n_node
    assert len(dual.senders) < len(extended.senders)


def test_adaptive_refinement_still_refuses_faces_indexing_missing_vertices(noisy_sphere):
    vertices, faces = noisy_sphere
    broken = faces.copy()
    broken[0, 0] = len(vertices) + 3
    with pytest.raises(mesh.MeshError, match="index missing vertices"):
        refinement.refine_adaptive(vertices, broken)
