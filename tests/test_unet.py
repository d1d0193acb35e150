import jax
import jax.numpy as jnp
import numpy as np
import pytest
import trimesh

from jaxdenoise import facet_graph as fg
from jaxdenoise import graph as pg
from jaxdenoise import mesh as jm
from jaxdenoise import unet
from tests.helpers import icosphere_inputs, morton_hierarchy

CONFIG = unet.UNetConfig()


@pytest.fixture(scope="module")
def sphere():
    features, hierarchy, n_face = icosphere_inputs(2)
    return jnp.asarray(features), pg.to_device(hierarchy), n_face


@pytest.fixture(scope="module")
def params():
    return unet.init_params(jax.random.key(0), CONFIG)


@pytest.fixture(scope="module")
def apply_jit():
    return jax.jit(unet.apply, static_argnums=3)


def test_parameter_count_matches_closed_form_and_paper():
    for assignment in ("paper", "translation_invariant"):
        config = CONFIG.replace(assignment=assignment)
        counted = sum(a.size for a in jax.tree_util.tree_leaves(unet.init_params(jax.random.key(0), config)))
        assert counted == unet.n_params(config)
        assert 0.40e6 <= counted <= 0.52e6  # "about 0.46 M" (reference.md)
    assert unet.n_params(CONFIG) == 474_199
    multi = CONFIG.replace(multi_scale=True)
    assert unet.n_params(multi) == unet.n_params(CONFIG) + (64 + 128) * 1024 + 2 * (1024 + 3 * 1024 + 3)


def test_unit_normals_on_real_rows_zero_on_padding(sphere, params, apply_jit):
    features, hierarchy, n_face = sphere
    normals = np.asarray(apply_jit(params, features, hierarchy, CONFIG))
    assert normals.shape == (features.shape[0], 3)
    np.testing.assert_allclose(np.linalg.norm(normals[:n_face], axis=1), 1.0, atol=1e-5)
    assert np.all(normals[n_face:] == 0.0)


def test_jit_matches_eager(sphere, params, apply_jit):
    features, hierarchy, _ = sphere
    eager = unet.apply(params, features, hierarchy, CONFIG)
    np.testing.assert_allclose(np.asarray(apply_jit(params, features, hierarchy, CONFIG)), np.asarray(eager), atol=1e-5)


def test_rows_argument_runs_the_head_on_those_rows(sphere, params, apply_jit):
    features, hierarchy, n_face = sphere
    rows = jnp.asarray(np.random.default_rng(0).choice(n_face, 50, replace=False), jnp.int32)
    full = apply_jit(params, features, hierarchy, CONFIG)
    sampled = jax.jit(unet.apply, static_argnums=3)(params, features, hierarchy, CONFIG, rows)
    np.testing.assert_allclose(np.asarray(sampled), np.asarray(full[rows]), atol=1e-6)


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
    identity = np.arange(n)
    base_features, base_h, graphs = _relabelled_inputs(
        prepared, identity, np.arange(graphs_n(prepared, 1)), np.arange(graphs_n(prepared, 2))
    )
    perm = rng.permutation(n)
    sigma1 = rng.permutation(graphs[1].n_node)
    sigma2 = rng.permutation(graphs[2].n_node)
    features, hierarchy, _ = _relabelled_inputs(prepared, perm, sigma1, sigma2)
    config = CONFIG.replace(multi_scale=True)
    params = unet.init_params(jax.random.key(3), config)
    run = jax.jit(unet.apply, static_argnums=3)
    base = [np.asarray(a) for a in run(params, base_features, base_h, config)]
    permuted = [np.asarray(a) for a in run(params, features, hierarchy, config)]
    np.testing.assert_allclose(permuted[0][:n], base[0][perm], atol=1e-5)
    # Level-1 and level-2 heads: new node sigma[a] holds old node a.
    np.testing.assert_allclose(permuted[1][sigma1], base[1][: graphs[1].n_node], atol=1e-5)
    np.testing.assert_allclose(permuted[2][sigma2], base[2][: graphs[2].n_node], atol=1e-5)
    # A permutation that ignores the graph changes the result: the test can fail.
    assert not np.allclose(permuted[0][:n], base[0][:n], atol=1e-3)


def graphs_n(prepared, level):
    barycentres = jm.face_barycentres(prepared.vertices, prepared.faces)
    graphs, _ = morton_hierarchy(prepared.faces, barycentres)
    return graphs[level].n_node


def test_multi_scale_heads_and_gradients(sphere):
    features, hierarchy, n_face = sphere
    config = CONFIG.replace(multi_scale=True, assignment="translation_invariant")
    params = unet.init_params(jax.random.key(4), config)
    outputs = unet.apply(params, features, hierarchy, config)
    assert [o.shape[0] for o in outputs] == [g.node_mask.shape[0] for g in hierarchy.graphs]
    for normals, graph in zip(outputs, hierarchy.graphs):
        mask = np.asarray(graph.node_mask)
        np.testing.assert_allclose(np.linalg.norm(np.asarray(normals)[mask], axis=1), 1.0, atol=1e-5)
        assert np.all(np.asarray(normals)[~mask] == 0.0)

    rows = jnp.arange(0, n_face, 3, dtype=jnp.int32)
    target = features[rows, :3]

    def loss(params):
        predicted = unet.apply(params, features, hierarchy, CONFIG, rows)
        return jnp.mean(jnp.sum((predicted - target) ** 2, axis=1))

    base_params = unet.init_params(jax.random.key(5), CONFIG)
    grads = jax.jit(jax.grad(loss))(base_params)
    leaves = jax.tree_util.tree_leaves(grads)
    assert all(np.all(np.isfinite(np.asarray(g))) for g in leaves)
    # Every layer receives gradient (no dead branch in the U-Net wiring).
    for name in unet.conv_shapes(CONFIG):
        assert float(jnp.abs(grads[name]["W"]).max()) > 0.0, name


def _identity_head(params, config):
    """Head weights that return each face's own input normal: zero on the U-Net's features, and
    the pair (n, -n) through the leaky ReLU, since lrelu(t) - lrelu(-t) = (1 + slope) t."""
    w0 = config.widths[0]
    hidden = np.zeros((w0 + 3, config.head_width), np.float32)
    hidden[w0:, :3], hidden[w0:, 3:6] = np.eye(3), -np.eye(3)
    out = np.zeros((config.head_width, 3), np.float32)
    out[:3], out[3:6] = np.eye(3), -np.eye(3)
    out /= 1.0 + config.negative_slope
    head = {"hidden": {"w": jnp.asarray(hidden), "b": jnp.zeros(config.head_width)},
            "out": {"w": jnp.asarray(out), "b": jnp.zeros(3)}}
    return {**params, "head0": head}


@pytest.mark.parametrize("frame", ["none", "principal_axes"])
def test_head_that_sees_the_input_normal_can_return_it_exactly(sphere, frame):
    # Without the option no face sees its own normal apart from its neighbours' (FeaSt averages
    # over the neighbourhood), so the identity, the right answer on a clean mesh, is out of reach.
    features, hierarchy, n_face = sphere
    config = CONFIG.replace(head_sees_normal=True, frame=frame)
    assert unet.n_params(config) == unet.n_params(CONFIG) + 3 * 1024
    params = _identity_head(unet.init_params(jax.random.key(0), config), config)
    normals = np.asarray(unet.apply(params, features, hierarchy, config))
    np.testing.assert_allclose(normals[:n_face], np.asarray(features[:n_face, :3]), atol=1e-5)
    rows = jnp.arange(0, n_face, 7, dtype=jnp.int32)
    on_rows = np.asarray(unet.apply(params, features, hierarchy, config, rows))
    np.testing.assert_allclose(on_rows, np.asarray(features[rows, :3]), atol=1e-5)


def test_assignment_init_std_decides_whether_the_first_assignment_starts_uniform(sphere):
    from jaxdenoise import feast

    features, hierarchy, _ = sphere
    g0 = hierarchy.graphs[0]
    real = np.asarray(g0.node_mask)[np.asarray(g0.receivers)]
    largest = {}
    for std in (0.05, 1.0):
        params = unet.init_params(jax.random.key(0), CONFIG.replace(assignment_init_std=std))
        assert np.std(np.asarray(params["down0"]["u"])) == pytest.approx(std, rel=0.3)
        q = jax.nn.softmax(feast.assignment_logits(params["down0"], features, g0, "paper"), axis=-1)
        largest[std] = float(np.asarray(q)[real].max(axis=1).mean())
    assert largest[0.05] < 0.15  # 1/9 = 0.11: a plain mean over the neighbourhood
    assert largest[1.0] > 0.3
    with pytest.raises(ValueError, match="assignment_init_std"):
        CONFIG.replace(assignment_init_std=-1.0)


@pytest.mark.parametrize("frame", ["none", "principal_axes"])
def test_without_barycentre_features_only_the_normals_and_the_frame_matter(sphere, params, apply_jit, frame):
    features, hierarchy, n_face = sphere
    blind = CONFIG.replace(barycentre_features=False, frame=frame)
    assert unet.n_params(blind) == unet.n_params(CONFIG)  # the inputs are zeroed, not dropped
    # Moving every barycentre by the same offset keeps the principal-axis frame (made unique by
    # stretching and skewing the sphere's barycentres), so a blind network's output stays the
    # same while the paper's changes.
    centres = features[:n_face, 3:6]
    features = features.at[:n_face, 3:6].set(centres * jnp.array([1.0, 0.7, 0.4]) + 0.5 * centres**2)
    moved = features.at[:n_face, 3:6].add(jnp.array([0.3, -0.2, 0.1]))
    seeing = CONFIG.replace(frame=frame)
    out = {name: (np.asarray(apply_jit(params, features, hierarchy, c)), np.asarray(apply_jit(params, moved, hierarchy, c)))
           for name, c in (("blind", blind), ("seeing", seeing))}
    np.testing.assert_allclose(*out["blind"], atol=1e-6)
    assert np.abs(out["seeing"][0] - out["seeing"][1]).max() > 1e-3
    # ... and it is not constant in the normals.
    flipped = features.at[:n_face, :3].multiply(-1.0)
    assert np.abs(np.asarray(apply_jit(params, flipped, hierarchy, blind)) - out["blind"][0]).max() > 1e-3


def test_he_init_keeps_the_signal_down_the_u_net_and_the_reference_init_does_not(sphere):
    features, hierarchy, _ = sphere
    with pytest.raises(ValueError, match="weight_init"):
        CONFIG.replace(weight_init="glorot")
    coarse_rms = {}
    for init in unet.WEIGHT_INITS:
        config = CONFIG.replace(weight_init=init)
        params = unet.init_params(jax.random.key(0), config)
        if init == "he":
            d_in = unet.conv_shapes(config)["bottom1"][0]
            assert np.std(np.asarray(params["bottom1"]["W"])) == pytest.approx((2 * 9 / d_in) ** 0.5, rel=0.05)
        taps = {}
        unet.apply(params, features, hierarchy, config, taps=taps)
        mask = np.asarray(hierarchy.graphs[2].node_mask)
        coarse_rms[init] = float(np.sqrt(np.mean(np.asarray(taps["bottom1"])[mask] ** 2)))
    input_rms = float(np.sqrt(np.mean(np.asarray(features)[np.asarray(hierarchy.graphs[0].node_mask)] ** 2)))
    assert 0.1 * input_rms < coarse_rms["he"] < 10 * input_rms, (coarse_rms, input_rms)
    assert coarse_rms["reference"] < 0.05 * input_rms, (coarse_rms, input_rms)


@pytest.mark.parametrize("frame", ["none", "principal_axes"])
def test_residual_coarse_heads_start_at_the_pooled_fine_normals_and_learn_a_correction(sphere, frame):
    features, hierarchy, n_face = sphere
    with pytest.raises(ValueError, match="coarse_heads"):
        unet.UNetConfig(coarse_heads="mean")
    config = CONFIG.replace(multi_scale=True, coarse_heads="residual", frame=frame, weight_init="he")
    params = unet.init_params(jax.random.key(6), config)
    fine, level1, level2 = (np.asarray(o, np.float64) for o in unet.apply(params, features, hierarchy, config))
    # At initialisation each coarse normal is the normalised mean of its children's, computed
    # here in numpy from the cluster maps (in the input's frame: the mean commutes with rotation).
    for children, parents, cluster, graph in ((fine, level1, hierarchy.clusters[0], hierarchy.graphs[1]),
                                               (level1, level2, hierarchy.clusters[1], hierarchy.graphs[2])):
        sums = np.zeros_like(parents)
        np.add.at(sums, np.asarray(cluster), children)
        mask = np.asarray(graph.node_mask)
        expected = sums[mask] / np.linalg.norm(sums[mask], axis=1, keepdims=True)
        np.testing.assert_allclose(parents[mask], expected, atol=1e-5)
        assert np.all(parents[~mask] == 0.0)
    # The coarse heads' last layers start at zero, yet get gradient: they learn a correction.
    target = jnp.asarray(np.tile([0.0, 0.0, 1.0], (level1.shape[0], 1)))
    grads = jax.grad(lambda p: jnp.sum((unet.apply(p, features, hierarchy, config)[1] - target) ** 2))(params)
    assert float(jnp.abs(params["head1"]["out"]["w"]).max()) == 0.0
    assert float(jnp.abs(grads["head1"]["out"]["w"]).max()) > 0.0
    with pytest.raises(ValueError, match="without rows"):
        unet.apply(params, features, hierarchy, config, jnp.arange(4, dtype=jnp.int32))


@pytest.mark.parametrize("frame", ["none", "principal_axes"])
def test_head_taps_give_the_head_what_it_sees(sphere, frame):
    # bench_head_refit refits the head alone on these: the level-0 head applied to them, taken
    # back out of the frame, must be the network's output exactly, blend and sign flip included.
    features, hierarchy, n_face = sphere
    config = CONFIG.replace(head_sees_normal=True, frame=frame, filter_blend=2, blend_bilateral=1, weight_init="he")
    params = unet.init_params(jax.random.key(3), config)
    blend = params["head0"]["blend"]
    params["head0"]["blend"] = {"w": 0.01 * jax.random.normal(jax.random.key(4), blend["w"].shape), "b": blend["b"] + 0.3}
    flip = jnp.diag(jnp.array([1.0, -1.0, -1.0]))
    taps = {}
    normals = np.asarray(unet.apply(params, features, hierarchy, config, frame_rotation=flip, head_taps=taps))
    assert taps["bases"].shape == (features.shape[0], config.blend_bases, 3)
    if frame == "none":  # no frame of its own: it works in the rotated coordinates
        np.testing.assert_array_equal(np.asarray(taps["axes"]), np.asarray(flip))
    head = unet.level0_head(params["head0"], taps["inputs"], config, taps["bases"])
    back = np.asarray(head @ taps["axes"])
    np.testing.assert_allclose(back[:n_face], normals[:n_face], atol=1e-5)
    # The blend matters here: without the bases the head gives other normals.
    alone = np.asarray(unet.level0_head(params["head0"], taps["inputs"], config) @ taps["axes"])
    assert np.max(np.abs(alone[:n_face] - normals[:n_face])) > 1e-2
