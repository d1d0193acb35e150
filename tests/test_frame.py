"""The principal-axis frame: a proper rotation, known axes, and a rotation-equivariant network."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import trimesh

from jaxdenoise import features, frame, graph, unet
from tests.helpers import TINY, apply_jit


def _random_rotation(seed) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.random(random_state=seed).as_matrix()


def _skewed_cloud(n=400, seed=0):
    # Spreads 3 > 2 > 1 along x, y, z and a skewed (exponential) distribution along each axis,
    # so that the axes and their signs are unique.
    rng = np.random.default_rng(seed)
    return rng.exponential(size=(n, 3)) * np.array([3.0, 2.0, 1.0])


def test_axes_of_a_known_cloud_and_a_proper_rotation():
    points = _skewed_cloud()
    axes = np.asarray(frame.principal_axes(jnp.asarray(points), jnp.ones(len(points), bool)))
    np.testing.assert_allclose(axes @ axes.T, np.eye(3), atol=1e-5)
    assert np.linalg.det(axes) == pytest.approx(1.0, abs=1e-5)
    # Largest spread first, each axis pointing along the long tail of its exponential.
    np.testing.assert_allclose(np.abs(np.diag(axes)), 1.0, atol=0.05)
    assert (np.diag(axes) > 0).all()


def test_axes_follow_a_rotation_and_ignore_translation_and_masked_rows():
    points = _skewed_cloud()
    mask = np.ones(len(points) + 7, bool)
    mask[-7:] = False
    padded = np.concatenate([points, np.full((7, 3), 1e3)])  # padding rows must not count
    rotation = _random_rotation(4)
    axes = np.asarray(frame.principal_axes(jnp.asarray(padded), jnp.asarray(mask)))
    moved = padded @ rotation.T + np.array([5.0, -2.0, 0.5])
    axes_moved = np.asarray(frame.principal_axes(jnp.asarray(moved), jnp.asarray(mask)))
    np.testing.assert_allclose(axes_moved, axes @ rotation.T, atol=1e-4)


def _inputs():
    mesh = trimesh.creation.icosphere(3)
    vertices = np.asarray(mesh.vertices) * np.array([1.6, 1.0, 0.7])  # an ellipsoid: distinct axes
    vertices = vertices + 0.1 * vertices[:, :1] ** 2  # and skewed along x
    rng = np.random.default_rng(2)
    noisy = vertices + 0.01 * rng.normal(size=vertices.shape)
    inputs = features.network_inputs(noisy, np.asarray(mesh.faces))
    return jnp.asarray(inputs.features), graph.to_device(inputs.hierarchy), len(mesh.faces)


def test_to_frame_turns_normals_and_barycentres_and_from_frame_turns_back():
    rng = np.random.default_rng(0)
    data = rng.normal(size=(5, 8)).astype(np.float32)
    axes = _random_rotation(3).astype(np.float32)
    moved = np.asarray(frame.to_frame(jnp.asarray(data), jnp.asarray(axes)))
    np.testing.assert_allclose(moved[:, :3], data[:, :3] @ axes.T, atol=1e-5)
    np.testing.assert_allclose(moved[:, 3:6], data[:, 3:6] @ axes.T, atol=1e-5)
    np.testing.assert_array_equal(moved[:, 6:], data[:, 6:])  # further columns pass through
    np.testing.assert_allclose(np.asarray(frame.from_frame(jnp.asarray(moved[:, :3]), jnp.asarray(axes))),
                               data[:, :3], atol=1e-5)


def test_network_in_the_frame_is_rotation_equivariant_and_without_it_is_not():
    features_, hierarchy, n = _inputs()
    rotation = jnp.asarray(_random_rotation(7), jnp.float32)
    for kind, equivariant in (("principal_axes", True), ("none", False)):
        config = TINY.replace(frame=kind)
        params = unet.init_params(jax.random.key(0), config)
        turned = apply_jit(params, frame.to_frame(features_, rotation), hierarchy, config)
        expected = apply_jit(params, features_, hierarchy, config) @ rotation.T
        gap = float(jnp.abs(turned[:n] - expected[:n]).max())
        assert (gap < 1e-4) == equivariant, (kind, gap)


def test_unknown_frame_is_refused():
    with pytest.raises(ValueError, match="frame must be one of"):
        unet.UNetConfig(frame="pca")


def test_sign_flip_of_a_random_rotation_is_uniform_over_the_four_sign_choices():
    rng = np.random.default_rng(0)
    from scipy.spatial.transform import Rotation

    rotations = Rotation.random(2000, random_state=rng).as_matrix()
    flip = jax.jit(jax.vmap(frame.sign_flip_of))
    picks = [tuple(np.diag(f).astype(int)) for f in np.asarray(flip(jnp.asarray(rotations, jnp.float32)))]
    counts = {choice: picks.count(choice) for choice in set(picks)}
    assert set(counts) == {(1, 1, 1), (1, -1, -1), (-1, 1, -1), (-1, -1, 1)}
    assert all(abs(c / 2000 - 0.25) < 0.04 for c in counts.values()), counts
    # It reads the signs of the first two diagonal entries.
    for diagonal, index in (((1.0, 1.0, 1.0), 0), ((-1.0, 1.0, -1.0), 1), ((1.0, -1.0, -1.0), 2), ((-1.0, -1.0, 1.0), 3)):
        np.testing.assert_array_equal(frame.sign_flip_of(jnp.diag(jnp.array(diagonal))), frame.AXIS_SIGNS[index])


def test_the_sign_choices_are_the_four_right_handed_flips_of_the_axes_and_a_group():
    signs = frame.AXIS_SIGNS
    assert signs.shape == (4, 3, 3) and signs.dtype == np.float32
    np.testing.assert_array_equal(signs[0], np.eye(3))
    diagonals = {tuple(np.diag(r).astype(int)) for r in signs}
    assert diagonals == {(1, 1, 1), (1, -1, -1), (-1, 1, -1), (-1, -1, 1)}
    for r in signs:
        assert np.count_nonzero(r - np.diag(np.diag(r))) == 0 and np.linalg.det(r) == pytest.approx(1.0)
    # A group: the product of any two is in the set, so flipping the frame's signs only
    # reorders the set, which is why an average over it does not depend on the signs the frame chose.
    for a in signs:
        for b in signs:
            assert tuple(np.diag(a @ b).astype(int)) in diagonals
