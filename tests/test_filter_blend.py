"""``UNetConfig.filter_blend``: the level-0 head's output plus its blend of the noisy normal and
its k-pass neighbourhood means (and, with ``blend_bilateral``, its bilateral filterings)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import trimesh

from jaxdenoise import graph as pg
from jaxdenoise import baselines, train, unet, weights
from tests.helpers import mesh_inputs

CONFIG = unet.UNetConfig(weight_init="he", head_sees_normal=True)
PASSES = 3


@pytest.fixture(scope="module")
def noisy_sphere():
    sphere = trimesh.creation.icosphere(2)
    rng = np.random.default_rng(0)
    noisy = trimesh.Trimesh(sphere.vertices + 0.02 * rng.normal(size=sphere.vertices.shape), sphere.faces,
                            process=False)
    features, hierarchy, n_face = mesh_inputs(noisy)
    return jnp.asarray(features), pg.to_device(hierarchy), n_face, hierarchy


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


def test_neighbourhood_means_are_the_k_pass_means_and_zero_on_padding(noisy_sphere):
    features, hierarchy, n_face, host = noisy_sphere
    g0 = host.graphs[0]
    means = np.asarray(unet.neighbourhood_means(features[:, :3], hierarchy.graphs[0], PASSES))
    assert means.shape == (features.shape[0], PASSES + 1, 3)
    expected = _reference_means(np.asarray(features[:n_face, :3], np.float64), np.asarray(g0.senders),
                                np.asarray(g0.receivers), n_face, PASSES)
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


def test_bilateral_passes_match_the_bilateral_baseline_where_every_face_weighs_the_same():
    # The baseline weighs faces by area, the network's passes do not: on a mesh of equal areas the
    # two are the same filter, pass by pass, and near the ridge they are far from the input.
    roof = _roof()
    features, hierarchy, n_face = mesh_inputs(roof)
    areas = roof.area_faces
    assert np.allclose(areas, areas[0])
    features = jnp.asarray(features)
    passes = np.asarray(unet.bilateral_passes(features[:, :3], features[:, 3:6], pg.to_device(hierarchy).graphs[0], 3))
    assert passes.shape == (features.shape[0], 3, 3)
    for k in range(3):
        expected = baselines.bilateral_normals(roof.vertices, roof.faces, normal_iterations=k + 1,
                                               **unet.BLEND_BILATERAL)
        np.testing.assert_allclose(passes[:n_face, k], expected, atol=2e-5)
    assert np.all(passes[n_face:] == 0.0)
    # Not a trivial case: the filter turns the faces by the ridge.
    moved = np.degrees(np.arccos(np.clip(np.sum(passes[:n_face, 2] * np.asarray(features[:n_face, :3]), axis=1), -1, 1)))
    assert moved.max() > 1.0


@pytest.mark.parametrize("frame", ["none", "principal_axes"])
@pytest.mark.parametrize("chosen", [0, 2, 4])
def test_a_head_that_gives_only_one_blend_weight_returns_that_basis_exactly(noisy_sphere, frame, chosen):
    # Zero output layer, blend bias one-hot: the normal is the chosen basis (a pass's mean, or with
    # chosen > PASSES a bilateral pass), in the input's coordinates whatever frame the network works
    # in (both filters commute with a rotation).
    features, hierarchy, n_face, _ = noisy_sphere
    config = CONFIG.replace(filter_blend=PASSES, blend_bilateral=2, frame=frame)
    params = unet.init_params(jax.random.key(1), config)
    head = dict(params["head0"])
    head["out"] = jax.tree_util.tree_map(jnp.zeros_like, head["out"])
    head["blend"] = {"w": jnp.zeros_like(head["blend"]["w"]),
                     "b": jnp.zeros(config.blend_bases).at[chosen].set(1.0)}
    params = {**params, "head0": head}
    expected = np.asarray(unet.blending_normals(features, hierarchy.graphs[0], config))[:, chosen]
    if chosen > PASSES:  # the bilateral filtering, pass chosen - PASSES
        assert not np.allclose(expected[:n_face], np.asarray(unet.neighbourhood_means(
            features[:, :3], hierarchy.graphs[0], PASSES))[:n_face, chosen - PASSES], atol=1e-3)
    normals = np.asarray(unet.apply(params, features, hierarchy, config))
    np.testing.assert_allclose(normals[:n_face], expected[:n_face], atol=1e-5)
    assert np.all(normals[n_face:] == 0.0)
    rows = jnp.arange(1, n_face, 5, dtype=jnp.int32)
    np.testing.assert_allclose(np.asarray(unet.apply(params, features, hierarchy, config, rows)),
                               expected[np.asarray(rows)], atol=1e-5)


def test_a_model_without_the_blend_starts_a_blending_network_at_its_own_output(noisy_sphere, tmp_path):
    features, hierarchy, n_face, _ = noisy_sphere
    plain_config = CONFIG.replace(frame="principal_axes")
    plain = unet.init_params(jax.random.key(2), plain_config)
    path = weights.save_model(tmp_path / "plain.msgpack", plain, plain_config)
    config = plain_config.replace(filter_blend=PASSES)
    started = train.initial_params(path, unet.init_params(jax.random.key(3), config))
    np.testing.assert_array_equal(np.asarray(unet.apply(started, features, hierarchy, config)),
                                  np.asarray(unet.apply(plain, features, hierarchy, plain_config)))
    # And training can move it: the loss has a gradient on the blend weights.
    rows = jnp.arange(0, n_face, 2, dtype=jnp.int32)
    target = jnp.asarray(np.asarray(features[rows, 3:6]) / np.linalg.norm(features[rows, 3:6], axis=1, keepdims=True))

    def loss(params):
        return jnp.mean(jnp.sum((unet.apply(params, features, hierarchy, config, rows) - target) ** 2, axis=1))

    grads = jax.grad(loss)(started)
    assert float(jnp.abs(grads["head0"]["blend"]["w"]).max()) > 0.0


def test_a_blending_model_starts_a_network_with_bilateral_bases_at_its_own_output(noisy_sphere, tmp_path):
    features, hierarchy, n_face, _ = noisy_sphere
    old_config = CONFIG.replace(frame="principal_axes", filter_blend=PASSES)
    old = unet.init_params(jax.random.key(4), old_config)
    # A trained blend is not zero: give the saved one weights, which must carry over unchanged.
    old["head0"]["blend"] = {"w": 0.01 * jax.random.normal(jax.random.key(5), old["head0"]["blend"]["w"].shape),
                             "b": jnp.arange(PASSES + 1, dtype=jnp.float32) / 10}
    path = weights.save_model(tmp_path / "blend.msgpack", old, old_config)
    config = old_config.replace(blend_bilateral=2)
    started = train.initial_params(path, unet.init_params(jax.random.key(6), config))
    np.testing.assert_array_equal(np.asarray(started["head0"]["blend"]["w"][:, :PASSES + 1]),
                                  np.asarray(old["head0"]["blend"]["w"]))
    np.testing.assert_allclose(np.asarray(unet.apply(started, features, hierarchy, config)),
                               np.asarray(unet.apply(old, features, hierarchy, old_config)), atol=1e-6)
    rows = jnp.arange(0, n_face, 2, dtype=jnp.int32)
    target = jnp.asarray(np.asarray(features[rows, 3:6]) / np.linalg.norm(features[rows, 3:6], axis=1, keepdims=True))

    def loss(params):
        return jnp.mean(jnp.sum((unet.apply(params, features, hierarchy, config, rows) - target) ** 2, axis=1))

    new_columns = jax.grad(loss)(started)["head0"]["blend"]["w"][:, PASSES + 1:]
    assert float(jnp.abs(new_columns).max()) > 0.0


def test_the_blend_adds_its_weights_to_the_parameter_count():
    config = CONFIG.replace(filter_blend=4)
    counted = sum(a.size for a in jax.tree_util.tree_leaves(unet.init_params(jax.random.key(0), config)))
    assert counted == unet.n_params(config) == unet.n_params(CONFIG) + (1024 + 1) * 5
    wider = config.replace(blend_bilateral=3)
    counted = sum(a.size for a in jax.tree_util.tree_leaves(unet.init_params(jax.random.key(0), wider)))
    assert counted == unet.n_params(wider) == unet.n_params(config) + (1024 + 1) * 3


@pytest.mark.parametrize("changes, words", [({"filter_blend": -1}, "-1"), ({"filter_blend": 2.5}, "2.5"),
                                            ({"filter_blend": 2, "frame": "local"}, "local"),
                                            ({"filter_blend": 2, "blend_bilateral": -2}, "-2"),
                                            ({"blend_bilateral": 3}, "filter_blend")])
def test_a_blend_that_cannot_work_is_refused_by_value(changes, words):
    with pytest.raises(ValueError, match=words):
        CONFIG.replace(**changes)
