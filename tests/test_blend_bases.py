"""The filtered normals the level-0 head blends (``jaxdenoise.blend_bases``): the k-pass
neighbourhood means against a dense reference, the bilateral passes against bilateral normal
filtering, both zero on padding."""

import jax
import jax.numpy as jnp
import numpy as np
import trimesh

from jaxdenoise import blend_bases, filtering
from jaxdenoise import graph as pg
from tests.helpers import mesh_inputs, noisy_icosphere_on_device

PASSES = 3


def _reference_means(normals, senders, receivers, n, passes):
    """The k-pass means by a dense adjacency matrix: n_k = normalise(A n_{k-1})."""
    adjacency = np.zeros((n, n))
    real = (senders < n) & (receivers < n)
    np.add.at(adjacency, (receivers[real], senders[real]), 1.0)
    out, current = [normals], normals
    for _ in range(passes):
        summed = adjacency @ current
        current = summed / np.linalg.norm(summed, axis=1, keepdims=True)
        out.append(current)
    return np.stack(out, axis=1)


def test_neighbourhood_means_are_the_k_pass_means_and_zero_on_padding():
    features, hierarchy, n_face = noisy_icosphere_on_device()
    host_graph = jax.tree_util.tree_map(np.asarray, hierarchy.graphs[0])
    means = np.asarray(blend_bases.neighbourhood_means(features[:, :3], hierarchy.graphs[0], PASSES))
    assert means.shape == (features.shape[0], PASSES + 1, 3)
    expected = _reference_means(np.asarray(features[:n_face, :3], np.float64), host_graph.senders,
                                host_graph.receivers, n_face, PASSES)
    np.testing.assert_allclose(means[:n_face], expected, atol=1e-5)
    assert np.all(means[n_face:] == 0.0)
    # A pass smooths: on the noisy sphere the mean is nearer the true (radial) normal.
    radial = np.asarray(features[:n_face, 3:6]) / np.linalg.norm(features[:n_face, 3:6], axis=1, keepdims=True)
    cosines = [np.mean(np.sum(means[:n_face, k] * radial, axis=1)) for k in range(PASSES + 1)]
    assert cosines[1] > cosines[0] + 1e-3


def _roof(n: int = 8, slope: float = 0.7) -> trimesh.Trimesh:
    """A grid of n x n squares, two triangles each, folded along its middle column line into a
    symmetric roof: every triangle has the same area, and the ridge is a crease of 2 atan(slope)."""
    x, y = np.meshgrid(np.arange(n + 1, dtype=float), np.arange(n + 1, dtype=float), indexing="ij")
    vertices = np.stack([x.ravel(), y.ravel(), slope * (n / 2 - np.abs(x.ravel() - n / 2))], axis=1)
    index = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = index[:-1, :-1].ravel(), index[1:, :-1].ravel(), index[1:, 1:].ravel(), index[:-1, 1:].ravel()
    faces = np.concatenate([np.stack([a, b, c], axis=1), np.stack([a, c, d], axis=1)])
    return trimesh.Trimesh(vertices, faces, process=False)


def test_bilateral_passes_match_bilateral_filtering_where_every_face_weighs_the_same():
    # The filter weighs faces by area, the network's passes do not: on a mesh of equal areas the
    # two are the same filter, pass by pass, and near the ridge they are far from the input.
    roof = _roof()
    features, hierarchy, n_face = mesh_inputs(roof)
    areas = roof.area_faces
    assert np.allclose(areas, areas[0])
    features = jnp.asarray(features)
    graph0 = pg.to_device(hierarchy).graphs[0]
    passes = np.asarray(blend_bases.bilateral_passes(features[:, :3], features[:, 3:6], graph0, 3))
    assert passes.shape == (features.shape[0], 3, 3)
    for k in range(3):
        expected = filtering.bilateral_normals(roof.vertices, roof.faces, normal_iterations=k + 1,
                                               **blend_bases.BLEND_BILATERAL)
        np.testing.assert_allclose(passes[:n_face, k], expected, atol=2e-5)
    assert np.all(passes[n_face:] == 0.0)
    # Not a trivial case: the filter turns the faces by the ridge.
    moved = np.degrees(np.arccos(np.clip(np.sum(passes[:n_face, 2] * np.asarray(features[:n_face, :3]), axis=1), -1, 1)))
    assert moved.max() > 1.0
