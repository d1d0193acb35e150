"""The U-Net (``jaxdenoise.unet``): sizes, padding, rows, equivariances, the frame, the heads'
options (``head_sees_normal``, ``coarse_heads``, ``weight_init``, ``filter_blend`` and
``blend_bilateral``) and the saved form of its configuration."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import trimesh

from jaxdenoise import facet_graph as fg
from jaxdenoise import blend_bases, feast
from jaxdenoise import graph as pg
from jaxdenoise import mesh as jm
from jaxdenoise import unet
from tests.helpers import TINY, apply_jit, identity_head, morton_hierarchy, noisy_icosphere_on_device

PASSES = 3
# The options of the bundled network on the tiny one: every head option at once.
FULL = TINY.replace(frame="principal_axes", head_sees_normal=True, weight_init="he", filter_blend=PASSES,
                    blend_bilateral=2)


def _count(config) -> int:
    """Parameters that init_params makes, counted from their shapes (nothing is computed)."""
    shapes = jax.eval_shape(lambda key: unet.init_params(key, config), jax.random.key(0))
    return sum(a.size for a in jax.tree_util.tree_leaves(shapes))


@pytest.fixture(scope="module")
def sphere():
    """A noisy icosphere(2) (320 faces) with a Morton hierarchy: ``(features, hierarchy, n_face)``."""
    return noisy_icosphere_on_device()


@pytest.fixture(scope="module")
def host_graph(sphere):
    """Level 0 of the sphere's hierarchy in numpy."""
    return jax.tree_util.tree_map(np.asarray, sphere[1].graphs[0])


ROWS = slice(1, None, 5)  # the sampled rows of the tests below (one shape: one compile)


def _rows(n_face):
    return jnp.arange(n_face, dtype=jnp.int32)[ROWS]


def test_parameter_count_matches_closed_form_and_paper():
    config = unet.UNetConfig()
    for assignment in ("paper", "translation_invariant"):
        changed = config.replace(assignment=assignment)
        assert _count(changed) == unet.n_params(changed)
        assert 0.40e6 <= _count(changed) <= 0.52e6  # "about 0.46 M" (reference.md)
    assert unet.n_params(config) == 474_199
    multi = config.replace(multi_scale=True)
    assert _count(multi) == unet.n_params(multi) == unet.n_params(config) + (64 + 128) * 1024 + 2 * (1024 + 3 * 1024 + 3)
    seeing = config.replace(head_sees_normal=True)
    assert _count(seeing) == unet.n_params(seeing) == unet.n_params(config) + 3 * 1024
    blend = config.replace(filter_blend=4)
    assert _count(blend) == unet.n_params(blend) == unet.n_params(config) + (1024 + 1) * 5
    wider = blend.replace(blend_bilateral=3)
    assert _count(wider) == unet.n_params(wider) == unet.n_params(blend) + (1024 + 1) * 3
    assert unet.conv_shapes(config)["fuse0"] == (64, 32) and unet.head_inputs(seeing) == {"head0": 35}


@pytest.mark.parametrize("config", [TINY, FULL], ids=["paper", "every_option"])
def test_unit_normals_on_real_rows_zero_on_padding(sphere, config):
    features, hierarchy, n_face = sphere
    params = unet.init_params(jax.random.key(0), config)
    normals = np.asarray(apply_jit(params, features, hierarchy, config))
    assert normals.shape == (features.shape[0], 3) and n_face < features.shape[0]
    np.testing.assert_allclose(np.linalg.norm(normals[:n_face], axis=1), 1.0, atol=1e-5)
    assert np.all(normals[n_face:] == 0.0)
    # The rows argument runs the head on those rows only, with the same result.
    rows = _rows(n_face)
    sampled = np.asarray(apply_jit(params, features, hierarchy, config, rows))
    np.testing.assert_allclose(sampled, normals[np.asarray(rows)], atol=1e-6)


def test_every_layer_reaches_the_output(sphere):
    # No dead branch in the U-Net's wiring: changing any convolution's or head's weights changes
    # the normals (which is also what lets each of them receive gradient). He's init, so that the
    # signal reaches the coarsest level.
    features, hierarchy, n_face = sphere
    params = unet.init_params(jax.random.key(5), FULL)
    base = np.asarray(apply_jit(params, features, hierarchy, FULL))[:n_face]
    for name in list(unet.conv_shapes(FULL)) + ["head0"]:
        layer = params[name]
        if "W" in layer:
            changed = {**layer, "W": layer["W"] * 3.0}
        else:
            changed = {**layer, "out": {**layer["out"], "w": -layer["out"]["w"]}}
        out = np.asarray(apply_jit({**params, name: changed}, features, hierarchy, FULL))[:n_face]
        assert np.abs(out - base).max() > 1e-4, name


def _relabelled_inputs(prepared, perm, sigma1, sigma2):
    """Inputs of the mesh with faces permuted by ``perm`` and coarse nodes relabelled.

    New face k is old face ``perm[k]``; new level-1 node ``sigma1[a]`` is old node a (same for
    level 2 with ``sigma2``); coarse graphs are rebuilt from the relabelled clusters.
    """
    normals, _ = jm.face_normals_and_areas(prepared.vertices, prepared.faces)
    barycentres = jm.face_barycentres(prepared.vertices, prepared.faces)
    graphs, clusters = morton_hierarchy(prepared.faces, barycentres)
    c0 = sigma1[clusters[0][perm]]
    inv1 = np.argsort(sigma1)
    c1 = sigma2[clusters[1][inv1]]
    g0 = fg.facet_graph(prepared.faces[perm])
    g1, _ = fg.coarse_graph(g0, c0, graphs[1].n_node)
    g2, _ = fg.coarse_graph(g1, c1, graphs[2].n_node)
    hierarchy = pg.to_device(pg.pad_hierarchy([g0, g1, g2], [c0, c1]))
    n_pad = hierarchy.graphs[0].node_mask.shape[0]
    features = pg.pad_rows(np.concatenate([normals, barycentres], axis=1)[perm].astype(np.float32), n_pad)
    return jnp.asarray(features), hierarchy, graphs


def test_face_permutation_equivariance():
    prepared = jm.prepare(trimesh.creation.icosphere(2))
    n = prepared.n_faces
    rng = np.random.default_rng(1)
    graphs, _ = morton_hierarchy(prepared.faces, jm.face_barycentres(prepared.vertices, prepared.faces))
    base_features, base_h, _ = _relabelled_inputs(prepared, np.arange(n), np.arange(graphs[1].n_node),
                                                  np.arange(graphs[2].n_node))
    perm = rng.permutation(n)
    sigma1 = rng.permutation(graphs[1].n_node)
    sigma2 = rng.permutation(graphs[2].n_node)
    features, hierarchy, _ = _relabelled_inputs(prepared, perm, sigma1, sigma2)
    config = TINY.replace(multi_scale=True)
    params = unet.init_params(jax.random.key(3), config)
    base = [np.asarray(a) for a in apply_jit(params, base_features, base_h, config)]
    permuted = [np.asarray(a) for a in apply_jit(params, features, hierarchy, config)]
    np.testing.assert_allclose(permuted[0][:n], base[0][perm], atol=1e-5)
    # Level-1 and level-2 heads: new node sigma[a] holds old node a.
    np.testing.assert_allclose(permuted[1][sigma1], base[1][: graphs[1].n_node], atol=1e-5)
    np.testing.assert_allclose(permuted[2][sigma2], base[2][: graphs[2].n_node], atol=1e-5)
    # A permutation that ignores the graph changes the result: the test can fail.
    assert not np.allclose(permuted[0][:n], base[0][:n], atol=1e-3)


def _rotation(seed):
    from scipy.spatial.transform import Rotation

    return jnp.asarray(Rotation.random(random_state=seed).as_matrix(), jnp.float32)


def test_a_rotated_frame_without_principal_axes_is_the_network_on_rotated_input(sphere):
    # frame="none": running in frame R is rotating the input by R and the output back.
    from jaxdenoise import frame

    features, hierarchy, n_face = sphere
    params = unet.init_params(jax.random.key(0), TINY)
    rotation = _rotation(1)
    in_frame = np.asarray(apply_jit(params, features, hierarchy, TINY, frame_rotation=rotation))
    by_hand = np.asarray(apply_jit(params, frame.to_frame(features, rotation), hierarchy, TINY)) @ np.asarray(rotation)
    np.testing.assert_allclose(in_frame, by_hand, atol=1e-5)
    # ... and it is a different network output (the untrained network is far from invariant).
    plain = np.asarray(apply_jit(params, features, hierarchy, TINY))
    assert np.abs(plain - in_frame).max() > 1e-2
    # The identity changes nothing.
    same = np.asarray(apply_jit(params, features, hierarchy, TINY, frame_rotation=jnp.eye(3)))
    np.testing.assert_allclose(same, plain, atol=1e-6)


def _with_blend(params, config, bias=None):
    """``params`` whose level-0 head blends with no weights but the bias ``bias``; with a
    ``bias``, the head's own output layer is zero, so its normal is that blend alone."""
    head = dict(params["head0"])
    if bias is not None:
        head["out"] = jax.tree_util.tree_map(jnp.zeros_like, head["out"])
    head["blend"] = {"w": jnp.zeros((config.head_width, config.blend_bases)),
                     "b": jnp.zeros(config.blend_bases) if bias is None else jnp.asarray(bias, jnp.float32)}
    return {**params, "head0": head}


def test_head_that_sees_the_input_normal_can_return_it_exactly(sphere):
    # Without the option no face sees its own normal apart from its neighbours' (FeaSt averages
    # over the neighbourhood), so the identity, the right answer on a clean mesh, is out of reach.
    # In the principal-axis frame, the normal goes in and comes back out of the frame.
    features, hierarchy, n_face = sphere
    params = _with_blend(identity_head(unet.init_params(jax.random.key(0), FULL), FULL), FULL)
    normals = np.asarray(apply_jit(params, features, hierarchy, FULL))
    np.testing.assert_allclose(normals[:n_face], np.asarray(features[:n_face, :3]), atol=1e-5)
    rows = _rows(n_face)
    on_rows = np.asarray(apply_jit(params, features, hierarchy, FULL, rows))
    np.testing.assert_allclose(on_rows, np.asarray(features[rows, :3]), atol=1e-5)


@pytest.mark.parametrize("chosen", [0, 2, 4])
def test_a_head_that_gives_only_one_blend_weight_returns_that_basis_exactly(sphere, host_graph, chosen):
    # Zero output layer, blend bias one-hot: the normal is the chosen basis (a pass's mean, or with
    # chosen > PASSES a bilateral pass), in the input's coordinates although the network works in
    # its principal-axis frame (both filters commute with a rotation).
    features, hierarchy, n_face = sphere
    params = _with_blend(unet.init_params(jax.random.key(1), FULL), FULL, np.eye(FULL.blend_bases)[chosen])
    expected = np.asarray(blend_bases.blending_normals(features, hierarchy.graphs[0], FULL))[:, chosen]
    if chosen > PASSES:  # the bilateral filtering, pass chosen - PASSES
        assert not np.allclose(expected[:n_face], np.asarray(blend_bases.neighbourhood_means(
            features[:, :3], hierarchy.graphs[0], PASSES))[:n_face, chosen - PASSES], atol=1e-3)
    normals = np.asarray(apply_jit(params, features, hierarchy, FULL))
    np.testing.assert_allclose(normals[:n_face], expected[:n_face], atol=1e-5)
    assert np.all(normals[n_face:] == 0.0)
    rows = _rows(n_face)
    np.testing.assert_allclose(np.asarray(apply_jit(params, features, hierarchy, FULL, rows)),
                               expected[np.asarray(rows)], atol=1e-5)


def test_a_blend_only_head_starts_as_the_identity_and_learns_only_blend_weights(sphere):
    # head_output="blend": no free output, the blend's bias one on the noisy normal. At the start
    # every face gets its own input normal back (in the input's coordinates, through the frame);
    # the gradient reaches the blend weights, and a step along it moves the normals.
    features, hierarchy, n_face = sphere
    config = FULL.replace(head_output="blend")
    params = unet.init_params(jax.random.key(2), config)
    assert "out" not in params["head0"] and _count(config) == unet.n_params(config)
    assert unet.n_params(config) == unet.n_params(FULL) - (config.head_width * 3 + 3)
    normals = np.asarray(apply_jit(params, features, hierarchy, config))
    np.testing.assert_allclose(normals[:n_face], np.asarray(features[:n_face, :3]), atol=1e-5)
    assert np.all(normals[n_face:] == 0.0)
    target = jnp.asarray(blend_bases.neighbourhood_means(features[:, :3], hierarchy.graphs[0], 1)[:, 1])
    loss = lambda p: -jnp.sum(unet.apply(p, features, hierarchy, config)[:n_face] * target[:n_face])  # noqa: E731
    grads = jax.grad(loss)(params)
    assert float(jnp.abs(grads["head0"]["blend"]["w"]).max()) > 0
    stepped = jax.tree_util.tree_map(lambda a, g: a - 0.1 * g, params, grads)
    assert float(loss(stepped)) < float(loss(params))


def _coarse_signal(params, features, hierarchy):
    """The root mean square of the bottom of the U-Net (after ``bottom1``), computed layer by
    layer as :func:`jaxdenoise.unet.apply` wires it, for the paper's assignment and layout."""
    g0, g1, g2 = hierarchy.graphs
    c0, c1 = hierarchy.clusters

    def conv(name, x, graph):
        return jax.nn.leaky_relu(feast.feast(params[name], x, graph), TINY.negative_slope)

    x = conv("down0", features, g0)
    x = conv("down1", unet.max_pool(x, c0, g1), g1)
    x = conv("bottom1", conv("bottom0", unet.max_pool(x, c1, g2), g2), g2)
    return jnp.sqrt(jnp.sum(jnp.where(g2.node_mask[:, None], x, 0.0) ** 2) / (jnp.sum(g2.node_mask) * x.shape[1]))


def test_he_init_keeps_the_signal_down_the_u_net_and_the_reference_init_does_not(sphere):
    features, hierarchy, n_face = sphere
    with pytest.raises(ValueError, match="weight_init"):
        TINY.replace(weight_init="glorot")
    signal = jax.jit(_coarse_signal)  # one program: both inits have the same shapes
    coarse_rms = {}
    for init in unet.WEIGHT_INITS:
        params = unet.init_params(jax.random.key(0), TINY.replace(weight_init=init))
        if init == "he":
            d_in = unet.conv_shapes(TINY)["bottom1"][0]
            assert np.std(np.asarray(params["bottom1"]["W"])) == pytest.approx((2 * TINY.m / d_in) ** 0.5, rel=0.1)
        coarse_rms[init] = float(signal(params, features, hierarchy))
    input_rms = float(np.sqrt(np.mean(np.asarray(features[:n_face]) ** 2)))
    assert 0.1 * input_rms < coarse_rms["he"] < 10 * input_rms, (coarse_rms, input_rms)
    assert coarse_rms["reference"] < 0.05 * input_rms, (coarse_rms, input_rms)


def test_residual_coarse_heads_start_at_the_pooled_fine_normals_and_learn_a_correction(sphere):
    features, hierarchy, n_face = sphere
    with pytest.raises(ValueError, match="coarse_heads"):
        unet.UNetConfig(coarse_heads="mean")
    config = TINY.replace(multi_scale=True, coarse_heads="residual", frame="principal_axes", weight_init="he")
    params = unet.init_params(jax.random.key(6), config)
    outputs = [np.asarray(o, np.float64) for o in apply_jit(params, features, hierarchy, config)]
    # At initialisation each coarse normal is the normalised mean of its children's, computed
    # here in numpy from the cluster maps (in the input's frame: the mean commutes with rotation).
    for level in (1, 2):
        children, parents = outputs[level - 1], outputs[level]
        cluster, graph = hierarchy.clusters[level - 1], hierarchy.graphs[level]
        sums = np.zeros_like(parents)
        np.add.at(sums, np.asarray(cluster), children)
        mask = np.asarray(graph.node_mask)
        expected = sums[mask] / np.linalg.norm(sums[mask], axis=1, keepdims=True)
        np.testing.assert_allclose(parents[mask], expected, atol=1e-5)
        assert np.all(parents[~mask] == 0.0)
    # The coarse heads' last layers start at zero, and they are used: a correction can be learned.
    assert float(jnp.abs(params["head1"]["out"]["w"]).max()) == 0.0
    head1 = {**params["head1"], "out": {**params["head1"]["out"], "b": jnp.array([0.5, -0.3, 0.2])}}
    moved = np.asarray(apply_jit({**params, "head1": head1}, features, hierarchy, config)[1])
    assert np.abs(moved - outputs[1]).max() > 1e-2
    with pytest.raises(ValueError, match="without rows"):  # raised while tracing: nothing runs
        apply_jit(params, features, hierarchy, config, jnp.arange(4, dtype=jnp.int32))


@pytest.mark.parametrize("changes, words", [
    ({"filter_blend": -1}, "-1"), ({"filter_blend": 2.5}, "2.5"), ({"filter_blend": True}, "True"),
    ({"filter_blend": 2, "blend_bilateral": -2}, "-2"), ({"blend_bilateral": 3}, "filter_blend"),
    ({"frame": "local"}, "frame must be one of"), ({"widths": (8, 16)}, "widths needs 3"),
    ({"in_features": 3}, "in_features must be at least 6"), ({"assignment": "softmax"}, "assignment must be"),
    ({"layout": "dense"}, "layout must be"), ({"in_features": 7}, "border_channel=False.*in_features=6"),
    ({"border_channel": True}, "in_features=6 does not match border_channel=True.*in_features=7"),
    ({"border_channel": 1, "in_features": 7}, "border_channel must be True or False"),
    ({"noise_channel": True}, "in_features=6 does not match.*noise_channel=True.*noise \\(7\\).*in_features=7"),
    ({"noise_channel": True, "border_channel": True, "in_features": 7}, "border, noise \\(8\\).*in_features=8"),
    ({"noise_channel": 1, "in_features": 7}, "noise_channel must be True or False"),
    ({"head_output": "blend"}, "head_output='blend'.*filter_blend is off"), ({"head_output": "mixed"}, "head_output must"),
])
def test_a_network_that_cannot_work_is_refused_by_value(changes, words):
    with pytest.raises(ValueError, match=words):
        TINY.replace(**changes)


def test_a_config_saved_before_the_border_channel_reads_as_one_without_it():
    saved = TINY.to_dict()
    del saved["border_channel"]
    assert unet.UNetConfig.from_dict(saved) == TINY and not TINY.border_channel
    bordered = TINY.replace(border_channel=True, in_features=7)
    assert unet.UNetConfig.from_dict(bordered.to_dict()) == bordered


def test_the_config_round_trips_and_reads_retired_fields_at_their_neutral_values_only():
    saved = FULL.to_dict()
    assert saved["widths"] == [8, 16, 16] and unet.UNetConfig.from_dict(saved) == FULL
    assert unet.UNetConfig.from_dict({**saved, **unet.RETIRED_FIELDS}) == FULL
    for name, value in (("frame_rings", 2), ("assignment_init_std", 1.0), ("barycentre_features", False),
                        ("prefilter", "bilateral"), ("head_sees_bases", True)):
        with pytest.raises(ValueError, match=f"old.msgpack uses the retired network option {name}"):
            unet.UNetConfig.from_dict({**saved, name: value}, "old.msgpack")
    with pytest.raises(ValueError, match="old.msgpack has unknown network options: depth, taps"):
        unet.UNetConfig.from_dict({**saved, "taps": 1, "depth": 4}, "old.msgpack")
    # Missing fields take their defaults (a file older than them).
    assert unet.UNetConfig.from_dict({"m": 4}) == unet.UNetConfig(m=4)


@pytest.mark.parametrize("rows", [7, 64, 1000])
def test_head_in_blocks_equals_the_head_at_once(rows):
    """The head's rows are independent: blocks of any size (a ragged last one too) give the same output."""
    config = FULL
    params = _with_blend(unet.init_params(jax.random.key(3), config), config)["head0"]
    params["blend"] = {"w": 0.1 * jax.random.normal(jax.random.key(6), params["blend"]["w"].shape),
                       "b": jnp.ones(config.blend_bases)}  # a blend that does something
    x = jax.random.normal(jax.random.key(4), (rows, params["hidden"]["w"].shape[0]))
    bases = jax.random.normal(jax.random.key(5), (rows, config.blend_bases, 3))
    whole = unet._head_output(params, x, 0.2, bases, block_rows=rows)
    for block in (1, 5, 64):
        np.testing.assert_allclose(unet._head_output(params, x, 0.2, bases, block_rows=block), whole, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(unet._head_output(params, x, 0.2, None, block_rows=5),
                               unet._head_output(params, x, 0.2, None, block_rows=rows), rtol=1e-5, atol=1e-5)


def test_zero_bias_init_zeroes_every_bias_and_assignment_constant_and_keeps_the_weights():
    with pytest.raises(ValueError, match="bias_init"):
        TINY.replace(bias_init="ones")
    random = unet.init_params(jax.random.key(3), TINY.replace(weight_init="reference"))
    zero = unet.init_params(jax.random.key(3), TINY.replace(weight_init="reference", bias_init="zero"))
    for name in unet.conv_shapes(TINY):
        assert float(jnp.abs(zero[name]["b"]).max()) == 0.0 and float(jnp.abs(zero[name]["c"]).max()) == 0.0
        assert float(jnp.abs(random[name]["b"]).max()) > 0.0
        for key in ("W", "u", "v"):
            assert np.array_equal(zero[name][key], random[name][key]), (name, key)
    for layer in ("hidden", "out"):
        assert float(jnp.abs(zero["head0"][layer]["b"]).max()) == 0.0
        assert np.array_equal(zero["head0"][layer]["w"], random["head0"][layer]["w"])


def _level0_option_starts_plain(sphere, field, off, in_layer):
    """A network with the level-0 option ``field="bilateral"`` (``off`` turns it off): two numbers
    per matrix more in down0, up0 and fuse0 alone, and the plain network's output at the start.
    Returns ``(config, params, out)``."""
    features, hierarchy, _ = sphere
    config = TINY.replace(weight_init="he", **{field: "bilateral"})
    plain_config = config.replace(**{field: off})
    assert _count(config) == unet.n_params(config) == unet.n_params(TINY) + 3 * 2 * TINY.m
    assert [n for n in unet.conv_shapes(config) if in_layer(config, n)] == ["down0", "up0", "fuse0"]
    params = unet.init_params(jax.random.key(4), config)
    plain = unet.init_params(jax.random.key(4), plain_config)
    out = np.asarray(apply_jit(params, features, hierarchy, config))
    np.testing.assert_allclose(out, np.asarray(apply_jit(plain, features, hierarchy, plain_config)), atol=1e-6)
    return config, params, out


def test_bilateral_edge_inputs_start_as_the_plain_network_and_reach_the_output(sphere):
    features, hierarchy, n_face = sphere
    config, params, out = _level0_option_starts_plain(sphere, "edge_inputs", "none", unet.edge_kinds)
    down0 = {**params["down0"], "e": jnp.full_like(params["down0"]["e"], 3.0).at[:, 0].set(-3.0)}
    moved = np.asarray(apply_jit({**params, "down0": down0}, features, hierarchy, config))
    assert np.abs(moved - out)[:n_face].max() > 1e-4


def test_neighbour_weights_start_as_the_plain_network_and_reach_the_output(sphere):
    features, hierarchy, n_face = sphere
    config, params, out = _level0_option_starts_plain(sphere, "neighbour_weights", "uniform", unet.neighbour_weighted)
    # Every weighted layer changes the output once its r moves.
    for name in ("down0", "up0", "fuse0"):
        layer = {**params[name], "r": jnp.full_like(params[name]["r"], 2.0)}
        moved = np.asarray(apply_jit({**params, name: layer}, features, hierarchy, config))
        assert np.abs(moved - out)[:n_face].max() > 1e-4, name
    with pytest.raises(ValueError, match="neighbour_weights must be one of"):
        TINY.replace(neighbour_weights="gaussian")
    # The spread start: matrix m's |n_i - n_j|^2 coefficient from 0 to twice the blend's bilateral one.
    spread = unet.init_params(jax.random.key(4), config.replace(neighbour_start="spread"))
    strongest = 2.0 / (2.0 * blend_bases.BLEND_BILATERAL["sigma_range"] ** 2)
    for name in ("down0", "up0", "fuse0"):
        np.testing.assert_allclose(np.asarray(spread[name]["r"][0]) * feast.NEIGHBOUR_WEIGHT_GAIN,
                                   np.linspace(0.0, strongest, TINY.m), rtol=1e-6)
        assert float(jnp.abs(spread[name]["r"][1]).max()) == 0.0
        assert all(np.array_equal(spread[name][k], params[name][k]) for k in params[name] if k != "r")
    assert "r" not in spread["down1"]
    started = np.asarray(apply_jit(spread, features, hierarchy, config.replace(neighbour_start="spread")))
    assert np.abs(started - out)[:n_face].max() > 1e-4
    with pytest.raises(ValueError, match="neighbour_start='spread' starts neighbour weights, which are off"):
        TINY.replace(neighbour_start="spread")
    with pytest.raises(ValueError, match="range_start=1.0 starts neighbour weights"):
        feast.init_params(jax.random.key(0), 3, 4, range_start=1.0)


def test_positions_in_the_assignment_only_make_the_network_translation_invariant(sphere):
    # Architecture 9: the barycentres reach the assignments as offsets alone, so moving the
    # whole mesh changes nothing; with them as features (the paper) it does.
    features, hierarchy, n_face = sphere
    with pytest.raises(ValueError, match="positions"):
        TINY.replace(positions="weights")
    mask = np.asarray(hierarchy.graphs[0].node_mask)[:, None]
    shifted = jnp.asarray(np.where(mask, np.asarray(features) + np.array([0, 0, 0, 0.7, -0.4, 0.3], np.float32), 0.0))
    for positions, invariant in (("assignment", True), ("features", False)):
        config = TINY.replace(positions=positions, weight_init="he")
        params = unet.init_params(jax.random.key(5), config)
        if positions == "assignment":
            assert params["down0"]["W"].shape[1] == 3 and _count(config) == unet.n_params(config)
            params = jax.tree_util.tree_map(lambda a: a, params)
            for name in unet.conv_shapes(config):  # offsets that matter
                params[name]["e"] = 2.0 * jax.random.normal(jax.random.key(6), params[name]["e"].shape)
        a = np.asarray(apply_jit(params, features, hierarchy, config))[:n_face]
        b = np.asarray(apply_jit(params, shifted, hierarchy, config))[:n_face]
        assert (np.abs(a - b).max() < 1e-4) == invariant, (positions, np.abs(a - b).max())
