"""The per-face frames of the first convolution (``UNetConfig(frame="local")``): proper
rotations built from the neighbourhood, FeaSt on per-edge inputs, and a network that turns
exactly with the mesh."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import trimesh

from jaxdenoise import feast, local_frame, train, unet
from tests.helpers import fixed_objective_losses
from tests.test_frame import TINY, _example


@pytest.fixture(scope="module")
def example():
    return _example()


def test_frames_are_rotations_whose_third_axis_is_the_mean_neighbourhood_normal(example):
    features = jnp.asarray(example.features)
    g0 = example.hierarchy.graphs[0]
    rotation = np.asarray(local_frame.local_frames(features, g0))
    n = example.n_faces
    np.testing.assert_allclose(np.einsum("nab,ncb->nac", rotation[:n], rotation[:n]), np.broadcast_to(np.eye(3), (n, 3, 3)),
                               atol=1e-5)
    np.testing.assert_allclose(np.linalg.det(rotation[:n]), 1.0, atol=1e-5)
    senders, receivers = np.asarray(g0.senders), np.asarray(g0.receivers)
    real = np.asarray(g0.node_mask)[receivers]
    summed = np.zeros((features.shape[0], 3))
    np.add.at(summed, receivers[real], np.asarray(features)[senders[real], :3])
    mean = summed[:n] / np.linalg.norm(summed[:n], axis=1, keepdims=True)
    np.testing.assert_allclose(rotation[:n, 2], mean, atol=1e-5)
    # In its own frame a face's normal is close to +z (the noise here is small).
    own, per_edge = local_frame.edge_features(features, g0, jnp.asarray(rotation))
    assert float(np.asarray(own)[:n, 2].min()) > 0.9
    # Offsets are in units of the mean neighbour distance.
    offsets = np.linalg.norm(np.asarray(per_edge)[real & (senders != receivers), 3:6], axis=1)
    assert offsets.mean() == pytest.approx(1.0, rel=1e-4)


def test_two_ring_frames_take_the_mean_of_the_one_ring_sums_and_ignore_padding(example):
    features = np.asarray(example.features)
    g0 = example.hierarchy.graphs[0]
    n = example.n_faces
    senders, receivers = np.asarray(g0.senders), np.asarray(g0.receivers)
    real = np.asarray(g0.node_mask)[receivers]
    once = np.zeros((features.shape[0], 3))
    np.add.at(once, receivers[real], features[senders[real], :3])
    twice = np.zeros_like(once)
    np.add.at(twice, receivers[real], once[senders[real]])
    expected = twice[:n] / np.linalg.norm(twice[:n], axis=1, keepdims=True)
    # Garbage in the padding rows must not leak into the real faces' frames.
    dirty = features.copy()
    dirty[n:] = 1e3
    rotation = np.asarray(local_frame.local_frames(jnp.asarray(dirty), g0, rings=2))
    np.testing.assert_allclose(rotation[:n, 2], expected, atol=1e-5)
    np.testing.assert_allclose(np.linalg.det(rotation[:n]), 1.0, atol=1e-5)
    # The wider mean differs from the one-ring mean on this noisy shape.
    one_ring = np.asarray(local_frame.local_frames(jnp.asarray(features), g0))
    assert np.abs(one_ring[:n, 2] - rotation[:n, 2]).max() > 1e-3
    with pytest.raises(ValueError, match="rings must be at least 1, got 0"):
        local_frame.local_frames(jnp.asarray(features), g0, rings=0)
    with pytest.raises(ValueError, match="frame_rings must be at least 1, got 0"):
        unet.UNetConfig(frame="local", frame_rings=0)


@pytest.mark.parametrize("assignment", ["paper", "translation_invariant"])
def test_feast_on_per_edge_inputs_is_feast_when_every_edge_brings_the_sender(example, assignment):
    g0 = example.hierarchy.graphs[0]
    x = jnp.asarray(example.features)
    params = feast.init_params(jax.random.key(1), 6, 8, 4, assignment, assignment_std=0.7)
    per_edge = jnp.where(g0.node_mask[g0.receivers][:, None], x[g0.senders], 0.0)
    ours = feast.feast_edge_inputs(params, x, per_edge, g0, assignment=assignment)
    reference = feast.feast(params, x, g0, assignment=assignment, layout="edges_aggregate_first")
    np.testing.assert_allclose(np.asarray(ours), np.asarray(reference), atol=1e-5)


def test_network_in_local_frames_turns_with_the_mesh_and_sees_more_than_the_mean(example):
    features = jnp.asarray(example.features)
    config = TINY.replace(frame="local")
    params = unet.init_params(jax.random.key(0), config)
    n = example.n_faces
    out = unet.apply(params, features, example.hierarchy, config)
    for seed in (7, 8):
        rotation = jnp.asarray(train.random_rotation(np.random.default_rng(seed)).astype(np.float32))
        turned = unet.apply(params, train.rotate_features(features, rotation), example.hierarchy, config)
        np.testing.assert_allclose(np.asarray(turned[:n]), np.asarray(out[:n] @ rotation.T), atol=2e-4)
    rows = jnp.arange(0, n, 5, dtype=jnp.int32)
    np.testing.assert_allclose(np.asarray(unet.apply(params, features, example.hierarchy, config, rows)),
                               np.asarray(out[rows]), atol=1e-5)
    assert np.allclose(np.linalg.norm(np.asarray(out[:n]), axis=1), 1.0, atol=1e-5)
    assert not np.asarray(out[n:]).any()


def test_local_frames_refuse_multi_scale():
    with pytest.raises(ValueError, match="multi_scale"):
        unet.UNetConfig(frame="local", multi_scale=True)


def test_a_local_frame_step_lowers_the_loss():
    mesh = trimesh.creation.box(extents=(1.0, 0.7, 0.4)).subdivide().subdivide().subdivide()
    rng = np.random.default_rng(0)
    noisy = np.asarray(mesh.vertices) + 0.01 * rng.normal(size=mesh.vertices.shape)
    example = train.make_example(noisy, np.asarray(mesh.vertices), np.asarray(mesh.faces))
    losses = fixed_objective_losses(train.TrainConfig(network=TINY.replace(frame="local"), sampled_faces=256),
                                    example, 25)
    assert losses[-1] < 0.7 * losses[0], losses
