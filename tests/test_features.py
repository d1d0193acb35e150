"""What the network sees (``jaxdenoise.features``): per-face inputs, face order, hierarchy, padding."""

import numpy as np
import pytest
import trimesh

from jaxdenoise import coarsening, facet_graph, features, graph, mesh


def _noisy_sphere(seed=0):
    sphere = trimesh.creation.icosphere(2)
    prepared = mesh.prepare(sphere)
    noisy = prepared.vertices + 0.01 * np.random.default_rng(seed).normal(size=prepared.vertices.shape)
    return noisy, prepared.faces


def test_face_features_are_the_unit_normal_then_the_barycentre():
    vertices, faces = _noisy_sphere()
    g = facet_graph.facet_graph(faces)
    out = features.face_features(vertices, faces, g)
    assert out.shape == (len(faces), features.N_FEATURES) and out.dtype == np.float32
    np.testing.assert_allclose(out[:, :3], mesh.face_normals_and_areas(vertices, faces)[0], atol=1e-6)
    np.testing.assert_allclose(out[:, 3:], mesh.face_barycentres(vertices, faces), atol=1e-6)


def test_a_zero_area_face_takes_its_neighbours_normal():
    box = trimesh.creation.box()
    vertices = np.asarray(box.vertices, dtype=np.float64)
    faces = np.vstack([box.faces, [[0, 0, 1]]])  # a zero-area face on the cube
    out = features.face_features(vertices, faces, facet_graph.facet_graph(faces))
    np.testing.assert_allclose(np.linalg.norm(out[:, :3], axis=1), 1.0, atol=1e-6)


def test_network_inputs_are_the_features_of_the_faces_in_morton_order_padded():
    vertices, faces = _noisy_sphere()
    inputs = features.network_inputs(vertices, faces)
    n = len(faces)
    np.testing.assert_array_equal(np.sort(inputs.order), np.arange(n))
    np.testing.assert_array_equal(inputs.order, mesh.morton_order(mesh.face_barycentres(vertices, faces)))
    ordered = faces[inputs.order]
    expected = features.face_features(vertices, ordered, facet_graph.facet_graph(ordered))
    n_pad = inputs.features.shape[0]
    assert n_pad == inputs.hierarchy.graphs[0].node_mask.shape[0] > n
    np.testing.assert_array_equal(inputs.features[:n], expected)
    assert not inputs.features[n:].any()
    # The padded hierarchy of those faces: three levels, ladder buckets, two cluster maps.
    assert len(inputs.hierarchy.graphs) == 3 and len(inputs.hierarchy.clusters) == 2
    assert int(inputs.hierarchy.graphs[0].node_mask.sum()) == n and n_pad == graph.bucket_size(n)
    h = coarsening.mesh_hierarchy(vertices, ordered, kind="extended", seed=0, levels=3, steps_per_level=2)
    assert [int(g.node_mask.sum()) for g in inputs.hierarchy.graphs] == [g.n_node for g in h.graphs]


def test_the_seed_orders_the_coarsening_and_the_graph_kind_its_graph_but_not_the_features():
    # A clean icosphere, whose coarsening weights tie everywhere: the seed breaks the ties.
    prepared = mesh.prepare(trimesh.creation.icosphere(2))
    vertices, faces = prepared.vertices, prepared.faces
    base = features.network_inputs(vertices, faces)
    again = features.network_inputs(vertices, faces)
    np.testing.assert_array_equal(base.hierarchy.clusters[0], again.hierarchy.clusters[0])
    reseeded = features.network_inputs(vertices, faces, seed=3)
    np.testing.assert_array_equal(reseeded.features, base.features)
    assert not np.array_equal(reseeded.hierarchy.clusters[0], base.hierarchy.clusters[0])
    dual = features.network_inputs(vertices, faces, graph_kind="dual")
    np.testing.assert_array_equal(dual.features, base.features)
    assert int(dual.hierarchy.graphs[0].node_mask.sum()) == int(base.hierarchy.graphs[0].node_mask.sum())
    # A dual graph has 3 neighbours and a self-loop per face of a closed mesh, the extended one more.
    real_edges = lambda inputs: int((np.asarray(inputs.hierarchy.graphs[0].receivers) < len(faces)).sum())  # noqa: E731
    assert real_edges(dual) == 4 * len(faces) < real_edges(base)


def test_the_border_channel_is_a_seventh_column_that_follows_its_face_into_morton_order():
    sphere = trimesh.creation.icosphere(2)
    vertices, faces = np.asarray(sphere.vertices), np.asarray(sphere.faces)
    marked = np.zeros(len(faces), dtype=bool)
    marked[[0, 7, 100]] = True
    inputs = features.network_inputs(vertices, faces, border=marked)
    plain = features.network_inputs(vertices, faces)
    n = len(faces)
    assert inputs.features.shape == (plain.features.shape[0], features.N_FEATURES_WITH_BORDER)
    np.testing.assert_array_equal(inputs.features[:, :6], plain.features)
    np.testing.assert_array_equal(inputs.features[:n, 6], marked[inputs.order].astype(np.float32))
    assert not inputs.features[n:].any()  # padding rows: zero in the border column too


def test_a_border_of_the_wrong_length_is_refused_with_the_counts():
    vertices, faces = _noisy_sphere()
    with pytest.raises(ValueError, match=f"each of the {len(faces)} faces, got shape \\[5\\]"):
        features.network_inputs(vertices, faces, border=np.zeros(5, dtype=bool))


def test_the_noise_channel_is_one_constant_column_after_the_border_and_zero_on_padding():
    sphere = trimesh.creation.icosphere(2)
    vertices, faces = np.asarray(sphere.vertices), np.asarray(sphere.faces)
    marked = np.zeros(len(faces), dtype=bool)
    marked[[3, 50]] = True
    plain = features.network_inputs(vertices, faces, border=marked)
    inputs = features.network_inputs(vertices, faces, border=marked, noise=0.75)
    n = len(faces)
    assert inputs.features.shape == (plain.features.shape[0], features.N_FEATURES_WITH_BORDER + 1)
    np.testing.assert_array_equal(inputs.features[:, :7], plain.features)
    np.testing.assert_array_equal(inputs.features[:n, 7], np.float32(0.75))
    assert not inputs.features[n:].any()
    alone = features.network_inputs(vertices, faces, noise=0.0)
    assert alone.features.shape[1] == 7 and not alone.features[:, 6].any()


@pytest.mark.parametrize("noise", [-0.1, float("nan"), float("inf"), np.ones(3)])
def test_a_noise_level_that_is_not_a_finite_number_at_least_zero_is_refused(noise):
    vertices, faces = _noisy_sphere()
    with pytest.raises(ValueError, match="noise must be a finite level >= 0"):
        features.network_inputs(vertices, faces, noise=noise)
