"""``jaxdenoise.training.graft``: a network started from a saved one it extends, at exactly the
saved one's output, and the mask of its new weights that a stage gives a rate of its own."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import trimesh

from jaxdenoise import unet, weights
from jaxdenoise.training import checkpoint, graft, losses
from jaxdenoise.training.examples import make_example
from tests.helpers import TINY, noisy_sphere_example, apply_jit, leaves_equal, tiny_train_config


@pytest.fixture(scope="module")
def example():
    return noisy_sphere_example()



def test_initial_params_refuse_a_missing_file_junk_and_other_shapes(tmp_path):
    template = unet.init_params(jax.random.key(1), TINY)
    with pytest.raises(FileNotFoundError, match="no file at"):
        graft.initial_params(tmp_path / "absent.msgpack", template)
    from flax import serialization

    (tmp_path / "junk.msgpack").write_bytes(serialization.msgpack_serialize({"step": 1}))
    with pytest.raises(ValueError, match="neither a checkpoint nor a model file"):
        graft.initial_params(tmp_path / "junk.msgpack", template)
    wider = TINY.replace(head_width=48)
    path = weights.save_model(tmp_path / "wide.msgpack", unet.init_params(jax.random.key(2), wider), wider)
    with pytest.raises(ValueError, match="params/head0/hidden/w of shape"):
        graft.initial_params(path, template)
    # A file of the same network gives its own parameters.
    same = weights.save_model(tmp_path / "same.msgpack", template, TINY)
    assert leaves_equal(graft.initial_params(same, unet.init_params(jax.random.key(3), TINY)), template)


def _moved(params, path, rows=None):
    """``params`` with the entry at ``path`` (keys) set to ones where ``rows`` (an index) says."""
    params = jax.tree_util.tree_map(lambda a: a, params)  # a copy of the dicts
    *keys, last = path
    leaf = params
    for key in keys:
        leaf = leaf[key]
    leaf[last] = leaf[last].at[rows if rows is not None else ...].set(1.0)
    return params


def _outputs(params, example, config):
    return np.asarray(apply_jit(params, jnp.asarray(example.features), example.hierarchy, config))


# Each network below starts from the one before it, so the tests chain four configurations.
PLAIN = TINY.replace(weight_init="he", frame="principal_axes")
SEEING = PLAIN.replace(head_sees_normal=True)
PASSES = 3
BLENDING = SEEING.replace(filter_blend=PASSES)
BILATERAL = BLENDING.replace(blend_bilateral=2)


def test_a_network_whose_head_did_not_see_the_normal_starts_a_seeing_one_at_its_output(example, tmp_path):
    config = tiny_train_config(network=PLAIN)
    state = checkpoint.init_state(config)
    path = checkpoint.save_checkpoint(tmp_path / "checkpoint.msgpack", state, config)
    params = graft.initial_params(path, unet.init_params(jax.random.key(1), SEEING))
    w0 = TINY.widths[0]
    assert params["head0"]["hidden"]["w"].shape == (w0 + 3, TINY.head_width)
    assert float(jnp.abs(params["head0"]["hidden"]["w"][w0:]).max()) == 0.0
    started = _outputs(params, example, SEEING)
    np.testing.assert_allclose(started, _outputs(state.params, example, PLAIN), atol=1e-6)
    # The new rows are used (so training can move them and use the face's own normal).
    moved = _outputs(_moved(params, ("head0", "hidden", "w"), slice(w0, None)), example, SEEING)
    assert np.abs(moved - started).max() > 1e-2


def test_a_model_without_the_blend_starts_a_blending_network_at_its_own_output(example, tmp_path):
    plain = unet.init_params(jax.random.key(2), SEEING)
    path = weights.save_model(tmp_path / "plain.msgpack", plain, SEEING)
    started = graft.initial_params(path, unet.init_params(jax.random.key(3), BLENDING))
    out = _outputs(started, example, BLENDING)
    np.testing.assert_array_equal(out, _outputs(plain, example, SEEING))
    # The blend weights start at zero, and are used.
    assert float(jnp.abs(started["head0"]["blend"]["w"]).max()) == 0.0
    assert np.abs(_outputs(_moved(started, ("head0", "blend", "b")), example, BLENDING) - out).max() > 1e-2


def test_a_blending_model_starts_a_network_with_bilateral_bases_at_its_own_output(example, tmp_path):
    old = unet.init_params(jax.random.key(4), BLENDING)
    # A trained blend is not zero: give the saved one weights, which must carry over unchanged.
    old["head0"]["blend"] = {"w": 0.01 * jax.random.normal(jax.random.key(5), old["head0"]["blend"]["w"].shape),
                             "b": jnp.arange(PASSES + 1, dtype=jnp.float32) / 10}
    path = weights.save_model(tmp_path / "blend.msgpack", old, BLENDING)
    started = graft.initial_params(path, unet.init_params(jax.random.key(6), BILATERAL))
    np.testing.assert_array_equal(np.asarray(started["head0"]["blend"]["w"][:, :PASSES + 1]),
                                  np.asarray(old["head0"]["blend"]["w"]))
    assert float(jnp.abs(started["head0"]["blend"]["w"][:, PASSES + 1:]).max()) == 0.0
    out = _outputs(started, example, BILATERAL)
    # float32 rounding only: the head's output and blend weights come from one product, whose
    # width (and so its order of summation) grows with the bases.
    np.testing.assert_allclose(out, _outputs(old, example, BLENDING), atol=5e-6)
    moved = _outputs(_moved(started, ("head0", "blend", "b"), slice(PASSES + 1, None)), example, BILATERAL)
    assert np.abs(moved - out).max() > 1e-2


BORDERED = PLAIN.replace(border_channel=True, in_features=7)


def test_a_six_input_model_starts_a_border_channel_network_at_its_own_output(tmp_path):
    sphere = trimesh.creation.icosphere(2)
    keep = np.asarray(sphere.vertices)[sphere.faces].mean(axis=1)[:, 2] < 0.5  # an open cap: real border faces
    faces = np.asarray(sphere.faces)[keep]
    noisy = np.asarray(sphere.vertices) + 0.02 * np.random.default_rng(1).normal(size=sphere.vertices.shape)
    plain_example = make_example(noisy, np.asarray(sphere.vertices), faces)
    bordered_example = make_example(noisy, np.asarray(sphere.vertices), faces, border_channel=True)
    assert bordered_example.features[:, 6].any()
    np.testing.assert_array_equal(bordered_example.features[:, :6], plain_example.features)
    old = unet.init_params(jax.random.key(7), PLAIN)
    path = weights.save_model(tmp_path / "six.msgpack", old, PLAIN)
    started = graft.initial_params(path, unet.init_params(jax.random.key(8), BORDERED))
    m, e = PLAIN.m, PLAIN.widths[0]
    assert started["down0"]["W"].shape == (m, 7, e) and started["down0"]["u"].shape == (7, m)
    for name in ("W", "u", "v"):
        new_input = started["down0"][name][:, 6] if name == "W" else started["down0"][name][6]
        assert float(jnp.abs(new_input).max()) == 0.0
    out = _outputs(started, bordered_example, BORDERED)
    # Equal up to float32 rounding: a contraction over 7 inputs sums in another order than over 6.
    np.testing.assert_allclose(out, _outputs(old, plain_example, PLAIN), atol=1e-6)
    # The new input's weights are used: once they move, the border changes the output.
    moved = _outputs(_moved(started, ("down0", "W"), (slice(None), 6)), bordered_example, BORDERED)
    assert np.abs(moved - out).max() > 1e-3
    # The first layer of another shape is still refused.
    other = unet.init_params(jax.random.key(9), PLAIN.replace(widths=(12, 16, 16)))
    with pytest.raises(ValueError, match="down0"):
        other_path = weights.save_model(tmp_path / "other.msgpack", other, PLAIN.replace(widths=(12, 16, 16)))
        graft.initial_params(other_path, unet.init_params(jax.random.key(8), BORDERED))


def test_a_border_channel_model_starts_a_network_with_the_noise_channel_too_at_its_own_output(tmp_path):
    sphere = trimesh.creation.icosphere(2)
    vertices = np.asarray(sphere.vertices)
    noisy = vertices + 0.02 * np.random.default_rng(2).normal(size=vertices.shape)
    bordered_example = make_example(noisy, vertices, np.asarray(sphere.faces), border_channel=True)
    both_example = make_example(noisy, vertices, np.asarray(sphere.faces), border_channel=True, noise_channel=True)
    assert both_example.features.shape[1] == 8 and both_example.features[0, 7] > 0
    both = BORDERED.replace(noise_channel=True, in_features=8)
    old = unet.init_params(jax.random.key(7), BORDERED)
    path = weights.save_model(tmp_path / "seven.msgpack", old, BORDERED)
    started = graft.initial_params(path, unet.init_params(jax.random.key(8), both))
    assert float(jnp.abs(started["down0"]["W"][:, 7]).max()) == 0.0
    out = _outputs(started, both_example, both)
    np.testing.assert_allclose(out, _outputs(old, bordered_example, BORDERED), atol=1e-6)
    moved = _outputs(_moved(started, ("down0", "W"), (slice(None), 7)), both_example, both)
    assert np.abs(moved - out).max() > 1e-3


def test_the_supplied_mask_marks_what_the_file_gave_and_a_new_weights_rate_speeds_up_only_the_rest(tmp_path):
    old = unet.init_params(jax.random.key(7), BORDERED)
    path = str(weights.save_model(tmp_path / "seven.msgpack", old, BORDERED))
    both = BORDERED.replace(noise_channel=True, in_features=8, edge_inputs="bilateral")
    mask = graft.supplied_mask(path, both)
    started = graft.initial_params(path, unet.init_params(jax.random.key(8), both))
    assert jax.tree_util.tree_structure(mask) == jax.tree_util.tree_structure(started)
    # The noise column of the first convolution and the edge weights are new; all else is the file's.
    np.testing.assert_array_equal(mask["down0"]["W"][:, :7], 1.0)
    np.testing.assert_array_equal(mask["down0"]["W"][:, 7], 0.0)
    np.testing.assert_array_equal(mask["down0"]["u"][7], 0.0)
    assert not mask["down0"]["e"].any() and mask["down1"]["W"].all()
    # One Adam step from the same gradients: the new weights move `rate` times as far, the others
    # exactly as far as without the option.
    config = tiny_train_config(network=both, init_from=path, new_weights_rate=10.0)
    plain = config.replace(new_weights_rate=1.0)
    grads = jax.tree_util.tree_map(lambda a: jnp.full(a.shape, 0.3, jnp.float32), started)

    def step(c):
        optimizer = losses.make_optimizer(c)
        updates, _ = optimizer.update(grads, optimizer.init(started), started)
        return updates

    fast, slow = step(config), step(plain)
    np.testing.assert_allclose(fast["down0"]["W"][:, 7], 10.0 * slow["down0"]["W"][:, 7], rtol=1e-6)
    np.testing.assert_allclose(fast["down0"]["e"], 10.0 * slow["down0"]["e"], rtol=1e-6)
    np.testing.assert_array_equal(fast["down0"]["W"][:, :7], slow["down0"]["W"][:, :7])
    np.testing.assert_array_equal(fast["head0"]["hidden"]["w"], slow["head0"]["hidden"]["w"])
    assert float(jnp.abs(slow["down0"]["W"][:, 7]).max()) > 0


@pytest.mark.parametrize("changes, words", [
    ({"new_weights_rate": 10.0}, "init_from is not set"),
    ({"new_weights_rate": 0.0, "init_from": "x.msgpack"}, "new_weights_rate must be a finite multiple > 0"),
    ({"new_weights_rate": float("inf"), "init_from": "x.msgpack"}, "new_weights_rate must be"),
    ({"new_weights_rate": True, "init_from": "x.msgpack"}, "new_weights_rate must be"),
])
def test_a_new_weights_rate_that_cannot_apply_is_refused(changes, words):
    with pytest.raises(ValueError, match=words):
        tiny_train_config(**changes)
