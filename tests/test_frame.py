"""The principal-axis frame: a proper rotation, known axes, and a rotation-equivariant network."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import trimesh

from jaxdenoise import frame, train, unet

TINY = unet.UNetConfig(m=4, widths=(8, 16, 16), head_width=32)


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
    rotation = train.random_rotation(np.random.default_rng(4))
    axes = np.asarray(frame.principal_axes(jnp.asarray(padded), jnp.asarray(mask)))
    moved = padded @ rotation.T + np.array([5.0, -2.0, 0.5])
    axes_moved = np.asarray(frame.principal_axes(jnp.asarray(moved), jnp.asarray(mask)))
    np.testing.assert_allclose(axes_moved, axes @ rotation.T, atol=1e-4)


def _example():
    mesh = trimesh.creation.icosphere(3)
    vertices = np.asarray(mesh.vertices) * np.array([1.6, 1.0, 0.7])  # an ellipsoid: distinct axes
    vertices = vertices + 0.1 * vertices[:, :1] ** 2  # and skewed along x
    rng = np.random.default_rng(2)
    noisy = vertices + 0.01 * rng.normal(size=vertices.shape)
    return train.make_example(noisy, vertices, np.asarray(mesh.faces))


def test_network_in_the_frame_is_rotation_equivariant_and_without_it_is_not():
    example = _example()
    features = jnp.asarray(example.features)
    rotation = jnp.asarray(train.random_rotation(np.random.default_rng(7)).astype(np.float32))
    n = example.n_faces
    for kind, equivariant in (("principal_axes", True), ("none", False)):
        config = TINY.replace(frame=kind)
        params = unet.init_params(jax.random.key(0), config)
        turned = unet.apply(params, train.rotate_features(features, rotation), example.hierarchy, config)
        expected = unet.apply(params, features, example.hierarchy, config) @ rotation.T
        gap = float(jnp.abs(turned[:n] - expected[:n]).max())
        assert (gap < 1e-4) == equivariant, (kind, gap)


def test_unknown_frame_is_refused():
    with pytest.raises(ValueError, match="frame must be one of"):
        unet.UNetConfig(frame="pca")


def test_sign_flip_of_a_random_rotation_is_uniform_over_the_four_sign_choices():
    rng = np.random.default_rng(0)
    picks = [tuple(np.diag(np.asarray(frame.sign_flip_of(jnp.asarray(train.random_rotation(rng), jnp.float32))))
                   .astype(int)) for _ in range(2000)]
    counts = {choice: picks.count(choice) for choice in set(picks)}
    assert set(counts) == {(1, 1, 1), (1, -1, -1), (-1, 1, -1), (-1, -1, 1)}
    assert all(abs(c / 2000 - 0.25) < 0.04 for c in counts.values()), counts
    # It reads the signs of the first two diagonal entries.
    for diagonal, index in (((1.0, 1.0, 1.0), 0), ((-1.0, 1.0, -1.0), 1), ((1.0, -1.0, -1.0), 2), ((-1.0, -1.0, 1.0), 3)):
        np.testing.assert_array_equal(frame.sign_flip_of(jnp.diag(jnp.array(diagonal))), frame.AXIS_SIGNS[index])


def test_training_with_sign_flips_sees_the_frame_in_the_sign_choice_its_rotation_draws():
    # A network in the principal-axis frame gives the same loss for any rotation of the example;
    # with sign flips, two rotations whose diagonals differ in sign give different frames, so
    # (for an untrained network) different losses, and the same flip gives the same loss.
    example = _example()
    config = TINY.replace(frame="principal_axes")
    params = unet.init_params(jax.random.key(1), config)
    rows = jnp.arange(200, dtype=jnp.int32)
    args = (jnp.asarray(example.features), example.hierarchy)
    tail = (rows, jnp.asarray(example.targets[:200]), jnp.ones(200, jnp.float32), config)
    rotation = jnp.asarray(train.random_rotation(np.random.default_rng(3)), jnp.float32)
    flipped = jnp.asarray(np.diag([-1.0, -1.0, 1.0]), jnp.float32) @ rotation  # other signs of R00, R11
    plain = [float(train.loss_fn(params, *args, r, *tail)) for r in (rotation, flipped)]
    assert plain[0] == pytest.approx(plain[1], abs=1e-3)
    with_flips = [float(train.loss_fn(params, *args, r, *tail, sign_flips=True)) for r in (rotation, flipped)]
    assert abs(with_flips[0] - with_flips[1]) > 1e-2
    same_flip = jnp.asarray(train.random_rotation(np.random.default_rng(11)), jnp.float32)
    same_flip = jnp.asarray(np.diag(np.sign(np.diag(np.asarray(same_flip))) * np.sign(np.diag(np.asarray(rotation)))),
                            jnp.float32) @ same_flip  # row signs set so its diagonal signs match rotation's
    assert float(train.loss_fn(params, *args, same_flip, *tail, sign_flips=True)) == pytest.approx(with_flips[0], abs=1e-3)


def test_sign_flips_need_the_principal_axis_frame_and_the_angle_loss():
    with pytest.raises(ValueError, match="needs network.frame='principal_axes'"):
        train.TrainConfig(network=TINY, frame_sign_flips=True)
    with pytest.raises(ValueError, match="angle loss only"):
        train.TrainConfig(network=TINY.replace(frame="principal_axes"), frame_sign_flips=True, loss="chamfer")
    with pytest.raises(ValueError, match="frame_sign_flips must be True or False"):
        train.TrainConfig(network=TINY.replace(frame="principal_axes"), frame_sign_flips="yes")
