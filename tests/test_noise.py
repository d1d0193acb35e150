"""Noise models: statistics match their definitions, seeds reproduce, inputs are untouched."""

import numpy as np
import pytest
import trimesh

from jaxdenoise.datasets import CNRDataset, default_meshes_dir
from jaxdenoise.mesh import mean_edge_length
from jaxdenoise.noise import LEVELS, add_noise, vertex_normals

MESHES = default_meshes_dir()


@pytest.fixture(scope="module")
def sphere():
    return trimesh.creation.icosphere(subdivisions=5)  # 10k faces


@pytest.mark.parametrize("level", list(LEVELS))
def test_normal_noise_statistics(sphere, level):
    before = sphere.vertices.copy()
    noisy = add_noise(sphere, level, seed=3)
    np.testing.assert_array_equal(sphere.vertices, before)
    np.testing.assert_array_equal(noisy.faces, sphere.faces)
    offset = noisy.vertices - sphere.vertices
    normals = vertex_normals(np.asarray(sphere.vertices), np.asarray(sphere.faces))
    along = np.einsum("ij,ij->i", offset, normals)
    l_e = mean_edge_length(np.asarray(sphere.vertices), np.asarray(sphere.faces))
    assert np.std(along) / l_e == pytest.approx(LEVELS[level], rel=0.05)
    cosine = np.abs(along) / np.linalg.norm(offset, axis=1)
    assert cosine.min() > 1 - 1e-9


def test_isotropic_and_impulsive(sphere):
    l_e = mean_edge_length(np.asarray(sphere.vertices), np.asarray(sphere.faces))
    offset = add_noise(sphere, 0.2, kind="isotropic", seed=1).vertices - sphere.vertices
    assert np.std(offset, axis=0) / l_e == pytest.approx([0.2] * 3, rel=0.06)
    normals = vertex_normals(np.asarray(sphere.vertices), np.asarray(sphere.faces))
    cosine = np.abs(np.einsum("ij,ij->i", offset, normals)) / np.linalg.norm(offset, axis=1)
    assert 0.4 < cosine.mean() < 0.6  # a random direction's mean |cos| is 1/2
    offset = add_noise(sphere, 1.0, kind="impulsive", fraction=0.05, seed=1).vertices - sphere.vertices
    moved = np.linalg.norm(offset, axis=1) > 0
    assert moved.mean() == pytest.approx(0.05, abs=0.002)
    assert np.std(np.linalg.norm(offset[moved], axis=1)) > 0


def _edge_correlation(sphere, offset):
    """Correlation of the normal displacement across the mesh's edges (0 for independent noise)."""
    normals = vertex_normals(np.asarray(sphere.vertices), np.asarray(sphere.faces))
    along = np.einsum("ij,ij->i", offset, normals)
    edges = np.asarray(sphere.edges_unique)
    return np.corrcoef(along[edges[:, 0]], along[edges[:, 1]])[0, 1], along


def test_smooth_noise_is_low_frequency_with_the_level_spread(sphere):
    before = sphere.vertices.copy()
    l_e = mean_edge_length(np.asarray(sphere.vertices), np.asarray(sphere.faces))
    offset = add_noise(sphere, "n2", kind="smooth", seed=2).vertices - sphere.vertices
    np.testing.assert_array_equal(sphere.vertices, before)
    correlation, along = _edge_correlation(sphere, offset)
    assert np.std(along) / l_e == pytest.approx(0.2, rel=1e-6)  # rescaled exactly
    assert np.allclose(np.abs(along), np.linalg.norm(offset, axis=1))  # along the normals
    assert correlation > 0.9
    white, _ = _edge_correlation(sphere, add_noise(sphere, "n2", seed=2).vertices - sphere.vertices)
    assert abs(white) < 0.05
    # more averaging passes, wider bumps: neighbours agree more
    wider, _ = _edge_correlation(sphere, add_noise(sphere, "n2", kind="smooth", seed=2, smoothing=80).vertices - sphere.vertices)
    narrower, _ = _edge_correlation(sphere, add_noise(sphere, "n2", kind="smooth", seed=2, smoothing=2).vertices - sphere.vertices)
    assert narrower < correlation < wider
    with pytest.raises(ValueError, match="smoothing must be a positive integer"):
        add_noise(sphere, "n2", kind="smooth", smoothing=0)


def test_seeds(sphere):
    a, b, c = (add_noise(sphere, "n1", seed=s).vertices for s in (7, 7, 8))
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    with pytest.raises(ValueError):
        add_noise(sphere, "n9")
    with pytest.raises(ValueError):
        add_noise(sphere, kind="pink")


@pytest.mark.skipif(MESHES is None, reason="shared meshes not found (set JAXDENOISE_MESHES)")
def test_real_pairs_follow_the_normal_model():
    pair = CNRDataset(MESHES / "synthetic", "train", names=["fandisk"])[0]
    v, f = np.asarray(pair.original.vertices), np.asarray(pair.original.faces)
    offset = np.asarray(pair.noisy.vertices) - v
    along = np.einsum("ij,ij->i", offset, vertex_normals(v, f))
    assert np.std(along) / mean_edge_length(v, f) == pytest.approx(0.3, rel=0.1)
    assert np.mean(np.abs(along) / np.linalg.norm(offset, axis=1)) > 0.98
