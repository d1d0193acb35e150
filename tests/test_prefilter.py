"""``UNetConfig(prefilter="bilateral")``: the bilateral-filtered normal as three more inputs,
computed as the baseline computes it, turned with the other vectors, end to end."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import trimesh

from jaxdenoise import baselines, facet_graph, mesh, pipeline, train, unet
from tests.helpers import fixed_objective_losses
from tests.test_frame import TINY

PREFILTERED = TINY.replace(prefilter="bilateral", in_features=9)


def _noisy_box():
    box = trimesh.creation.box(extents=(1.0, 0.7, 0.4)).subdivide().subdivide().subdivide().subdivide()
    rng = np.random.default_rng(0)
    return np.asarray(box.vertices), np.asarray(box.vertices) + 0.01 * rng.normal(size=box.vertices.shape), np.asarray(box.faces)


def test_features_hold_the_bilateral_normals_of_the_baseline():
    _, noisy, faces = _noisy_box()
    prepared = mesh.prepare(trimesh.Trimesh(noisy, faces, process=False))
    g = facet_graph.facet_graph(prepared.faces, "extended")
    plain = pipeline.face_features(prepared.vertices, prepared.faces, g)
    features = pipeline.face_features(prepared.vertices, prepared.faces, g, "bilateral")
    assert plain.shape[1] == 6 and features.shape[1] == 9
    np.testing.assert_array_equal(features[:, :6], plain)
    expected = baselines.bilateral_normals(prepared.vertices, prepared.faces, **pipeline.BILATERAL_PREFILTER)
    np.testing.assert_allclose(features[:, 6:], expected, atol=1e-6)
    # The filter brings a noisy box's normals closer to the truth.
    truth = np.asarray(trimesh.Trimesh(_noisy_box()[0], faces, process=False).face_normals)
    noisy_error = np.degrees(np.arccos(np.clip(np.sum(plain[:, :3] * truth, 1), -1, 1))).mean()
    filtered_error = np.degrees(np.arccos(np.clip(np.sum(features[:, 6:] * truth, 1), -1, 1))).mean()
    assert filtered_error < 0.7 * noisy_error, (filtered_error, noisy_error)
    with pytest.raises(ValueError, match="prefilter"):
        pipeline.face_features(prepared.vertices, prepared.faces, g, "guided")


def test_config_needs_the_three_inputs_and_a_known_prefilter():
    with pytest.raises(ValueError, match="in_features must be at least 9"):
        unet.UNetConfig(prefilter="bilateral")
    with pytest.raises(ValueError, match="prefilter must be one of"):
        unet.UNetConfig(prefilter="guided", in_features=9)
    assert unet.UNetConfig().extra_vectors == 0 and PREFILTERED.extra_vectors == 1


@pytest.mark.parametrize("frame", ["principal_axes", "local"])
def test_network_with_the_prefilter_turns_with_the_mesh(frame):
    # The example of test_frame (an ellipsoid skewed along x), built with the prefilter.
    mesh_ = trimesh.creation.icosphere(3)
    v = np.asarray(mesh_.vertices) * np.array([1.6, 1.0, 0.7])
    v = v + 0.1 * v[:, :1] ** 2
    noisy = v + 0.01 * np.random.default_rng(2).normal(size=v.shape)
    example = train.make_example(noisy, v, np.asarray(mesh_.faces), prefilter="bilateral")
    assert example.features.shape[1] == 9
    config = PREFILTERED.replace(frame=frame)
    params = unet.init_params(jax.random.key(0), config)
    features = jnp.asarray(example.features)
    n = example.n_faces
    rotation = jnp.asarray(train.random_rotation(np.random.default_rng(7)).astype(np.float32))
    turned = unet.apply(params, train.rotate_features(features, rotation, 1), example.hierarchy, config)
    expected = unet.apply(params, features, example.hierarchy, config) @ rotation.T
    np.testing.assert_allclose(np.asarray(turned[:n]), np.asarray(expected[:n]), atol=2e-4)
    # Leaving the prefiltered normal unturned breaks it: the test can fail.
    wrong = unet.apply(params, train.rotate_features(features, rotation, 0), example.hierarchy, config)
    assert float(jnp.abs(wrong[:n] - expected[:n]).max()) > 1e-3


def test_denoise_and_a_training_step_with_the_prefilter():
    clean, noisy, faces = _noisy_box()
    config = PREFILTERED.replace(frame="local")
    params = unet.init_params(jax.random.key(0), config)
    out = pipeline.denoise(trimesh.Trimesh(noisy, faces, process=False), params, config)
    assert out.faces.shape == faces.shape and np.isfinite(out.vertices).all()
    example = train.make_example(noisy, clean, faces, prefilter="bilateral")
    losses = fixed_objective_losses(train.TrainConfig(network=config, sampled_faces=256), example, 20)
    assert losses[-1] < 0.7 * losses[0], losses
