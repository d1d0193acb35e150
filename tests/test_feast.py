import jax
import jax.numpy as jnp
import numpy as np
import pytest
import trimesh
from jax.test_util import check_grads

from jaxdenoise import facet_graph as fg
from jaxdenoise import feast
from jaxdenoise import graph as pg
from jaxdenoise import mesh as jm

LAYOUTS = ("aggregate_first", "transform_first", "edges_aggregate_first", "edges_transform_first")

# One compiled program per layer shape and option (running eagerly compiles every operation apart).
feast_jit = jax.jit(feast.feast, static_argnames=("assignment", "layout", "checkpoint"))


def small_graph(subdivisions=1):
    prepared = jm.prepare(trimesh.creation.icosphere(subdivisions))
    return fg.facet_graph(prepared.faces)


def reference(params, x_assign, x_value, g: fg.FacetGraph, assignment):
    """Eq. 1-2 in dense float64: every (i, j, m) triple, masked by the adjacency."""
    p = {k: np.asarray(v, np.float64) for k, v in params.items()}
    n = g.n_node
    adjacency = np.zeros((n, n))
    adjacency[g.receivers, g.senders] = 1.0
    xa = np.asarray(x_assign, np.float64)
    xv = np.asarray(x_value, np.float64)
    if assignment == "paper":
        logits = (xa @ p["u"])[:, None, :] + (xa @ p["v"])[None, :, :] + p["c"]  # [i, j, m]
    else:
        logits = np.einsum("ijd,dm->ijm", xa[None, :, :] - xa[:, None, :], p["u"]) + p["c"]
    q = np.exp(logits - logits.max(-1, keepdims=True))
    q /= q.sum(-1, keepdims=True)
    transformed = np.einsum("mde,jd->jme", p["W"], xv)  # W_m x_j
    summed = np.einsum("ij,ijm,jme->ie", adjacency, q, transformed)
    return p["b"] + summed / adjacency.sum(1, keepdims=True)


def random_x(n_pad, d, n_real, seed=0):
    x = np.random.default_rng(seed).normal(size=(n_pad, d)).astype(np.float32)
    return x


# Width 4 sends most edges out of the neighbour table into the overflow list; it only changes
# the table, which the edge-list layouts do not read.
TABLE_WIDTHS = [(layout, width) for layout in LAYOUTS for width in
                ([None, 4] if not layout.startswith("edges") else [None])]


@pytest.mark.parametrize("assignment", feast.ASSIGNMENTS)
@pytest.mark.parametrize("layout, width", TABLE_WIDTHS)
def test_matches_dense_reference(assignment, layout, width):
    # width 4 forces most edges out of the neighbour table into the overflow list (an
    # icosphere face has 12 or 13 neighbours with itself), which must give the same sums.
    g = small_graph(1)
    padded = pg.to_device(pg.pad_graph(g, width=width))
    n_pad = padded.node_mask.shape[0]
    x = random_x(n_pad, 5, g.n_node)
    params = feast.init_params(jax.random.key(1), 5, 7, m=4, assignment=assignment)
    # Larger assignment weights than the init so that q is far from uniform.
    params = {**params, "u": params["u"] * 20, **({"v": params["v"] * 20} if "v" in params else {})}
    y = feast_jit(params, jnp.asarray(x), padded, assignment=assignment, layout=layout)
    want = reference(params, x[: g.n_node], x[: g.n_node], g, assignment)
    np.testing.assert_allclose(np.asarray(y[: g.n_node]), want, rtol=2e-5, atol=2e-6)
    assert np.all(np.asarray(y[g.n_node :]) == 0.0)


@pytest.mark.parametrize("shape", [(6, 32), (64, 32)])  # a narrow input and a wide one
def test_layouts_agree(shape):
    d_in, d_out = shape
    g = small_graph(2)
    padded = pg.to_device(pg.pad_graph(g))
    x = jnp.asarray(random_x(padded.node_mask.shape[0], d_in, g.n_node))
    params = feast.init_params(jax.random.key(2), d_in, d_out)
    ys = [feast_jit(params, x, padded, layout=layout) for layout in LAYOUTS + ("auto",)]
    for y in ys[1:]:
        np.testing.assert_allclose(np.asarray(y), np.asarray(ys[0]), rtol=1e-5, atol=1e-6)


def test_translation_invariant_assignment():
    # u.(x_j - x_i) ignores a common shift t, so y(x + t) - y(x) is exactly the value part
    # mean_j sum_m q_m(x) W_m t; the paper's form has no such property.
    g = small_graph(1)
    padded = pg.to_device(pg.pad_graph(g))
    n = g.n_node
    x = random_x(padded.node_mask.shape[0], 5, n)
    shift = np.random.default_rng(3).normal(size=5).astype(np.float32) * 3
    params = feast.init_params(jax.random.key(4), 5, 7, m=4, assignment="translation_invariant")
    params = {**params, "u": params["u"] * 20}
    q0 = feast.assignment_logits(params, jnp.asarray(x), padded, "translation_invariant")
    q1 = feast.assignment_logits(params, jnp.asarray(x + shift), padded, "translation_invariant")
    np.testing.assert_allclose(np.asarray(q1), np.asarray(q0), atol=1e-5)
    y0 = feast_jit(params, jnp.asarray(x), padded, assignment="translation_invariant")
    y1 = feast_jit(params, jnp.asarray(x + shift), padded, assignment="translation_invariant")
    value_part = reference(params, x[:n], np.broadcast_to(shift, (n, 5)), g, "translation_invariant")
    value_part -= np.asarray(params["b"], np.float64)
    np.testing.assert_allclose(np.asarray(y1 - y0)[:n], value_part, rtol=1e-4, atol=1e-5)

    paper = feast.init_params(jax.random.key(4), 5, 7, m=4, assignment="paper")
    p0 = feast.assignment_logits(paper, jnp.asarray(x), padded, "paper")
    p1 = feast.assignment_logits(paper, jnp.asarray(x + shift), padded, "paper")
    assert not np.allclose(np.asarray(p0), np.asarray(p1), atol=1e-3)


@pytest.mark.parametrize("layout", LAYOUTS)
def test_padding_neither_leaks_nor_depends_on_size(layout):
    g = small_graph(1)
    small = pg.to_device(pg.pad_graph(g))
    n_small = small.node_mask.shape[0]
    large = pg.to_device(pg.pad_graph(g, n_node_pad=n_small + 37, n_edge_pad=small.senders.shape[0] + 101))
    rng = np.random.default_rng(5)
    real = rng.normal(size=(g.n_node, 6)).astype(np.float32)
    # Different finite junk in the padding rows of each.
    x_small = np.concatenate([real, rng.normal(size=(n_small - g.n_node, 6)).astype(np.float32) * 100])
    x_large = np.concatenate([real, rng.normal(size=(n_small + 37 - g.n_node, 6)).astype(np.float32) * 100])
    params = feast.init_params(jax.random.key(6), 6, 8)
    y_small = feast_jit(params, jnp.asarray(x_small), small, layout=layout)
    y_large = feast_jit(params, jnp.asarray(x_large), large, layout=layout)
    np.testing.assert_allclose(np.asarray(y_small[: g.n_node]), np.asarray(y_large[: g.n_node]), rtol=1e-6, atol=1e-7)
    assert np.all(np.asarray(y_small[g.n_node :]) == 0.0)
    assert np.all(np.asarray(y_large[g.n_node :]) == 0.0)


# Both assignments and both table layouts (the edge-list layouts are plain sums, checked against
# the table ones above).
@pytest.mark.parametrize("assignment, layout", [("paper", "aggregate_first"), ("translation_invariant", "transform_first")])
def test_gradients_float64(assignment, layout):
    g = pg.pad_graph(small_graph(0))
    with jax.enable_x64(True):
        graph = pg.to_device(g)
        graph = graph._replace(inv_support=graph.inv_support.astype(jnp.float64))
        x = jnp.asarray(random_x(graph.node_mask.shape[0], 3, 20), jnp.float64)
        params = feast.init_params(jax.random.key(7), 3, 4, m=3, assignment=assignment)
        params = jax.tree_util.tree_map(lambda a: jnp.asarray(a, jnp.float64) * 10, params)

        @jax.jit
        def f(params, x):
            return feast.feast(params, x, graph, assignment=assignment, layout=layout)

        check_grads(f, (params, x), order=1, modes=("rev",), atol=1e-5, rtol=1e-5)
        # Forward mode too, through the checkpointed edge part.
        check_grads(f, (params, x), order=1, modes=("fwd",), atol=1e-5, rtol=1e-5)


def test_init_shapes_and_spreads_follow_the_arguments():
    params = feast.init_params(jax.random.key(8), 6, 16)
    assert params["W"].shape == (9, 6, 16) and params["v"].shape == (6, 9) and params["u"].shape == (6, 9)
    assert params["b"].shape == (16,) and params["c"].shape == (9,)
    params = feast.init_params(jax.random.key(9), 32, 64, weight_std=0.5)
    assert np.std(np.asarray(params["W"])) == pytest.approx(0.5, rel=0.05)
    # The assignment weights keep the reference's spread whatever the weights' (a plain mean at first).
    assert np.std(np.asarray(params["u"])) == pytest.approx(feast.WEIGHT_STD, rel=0.2)
    assert np.std(np.asarray(params["v"])) == pytest.approx(feast.WEIGHT_STD, rel=0.2)
    assert feast.he_std(32, 9) == pytest.approx((2 * 9 / 32) ** 0.5)
    assert "v" not in feast.init_params(jax.random.key(9), 32, 64, assignment="translation_invariant")


def test_parameter_count_and_options():
    for assignment in feast.ASSIGNMENTS:
        params = feast.init_params(jax.random.key(0), 6, 32, assignment=assignment)
        assert sum(a.size for a in jax.tree_util.tree_leaves(params)) == feast.n_params(6, 32, 9, assignment)
    assert feast.n_params(6, 32) == 9 * 6 * 32 + 32 + 2 * 9 * 6 + 9
    assert feast.pick_layout(6, 32, 9) == "aggregate_first"
    assert feast.pick_layout(64, 32, 9) == "transform_first"
    with pytest.raises(ValueError, match="assignment"):
        feast.init_params(jax.random.key(0), 6, 32, assignment="softmax_over_neighbours")
    g = pg.to_device(pg.pad_graph(small_graph(0)))
    params = feast.init_params(jax.random.key(0), 6, 32)
    with pytest.raises(ValueError, match="layout"):
        feast.feast(params, jnp.zeros((g.node_mask.shape[0], 6)), g, layout="dense")
    with pytest.raises(ValueError, match="features"):
        feast.feast(params, jnp.zeros((g.node_mask.shape[0], 5)), g)
    feast.check_options("paper", "auto")
    for bad in (dict(assignment="nope"), dict(layout="nope")):
        with pytest.raises(ValueError, match=f"{next(iter(bad))} must be one of"):
            feast.check_options(**bad)


def _guide(n_pad, n_real, seed=0):
    """A random :class:`feast.EdgeGuide`: unit normals and positions on the real rows."""
    rng = np.random.default_rng(seed)
    normals = rng.normal(size=(n_pad, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    positions = rng.normal(size=(n_pad, 3))
    normals[n_real:], positions[n_real:] = 0.0, 0.0
    return normals.astype(np.float32), positions.astype(np.float32)


@pytest.mark.parametrize("kinds", [("bilateral",), ("offsets",), ("bilateral", "offsets")])
@pytest.mark.parametrize("layout, width", TABLE_WIDTHS)
def test_edge_terms_match_a_dense_reference(kinds, layout, width):
    # Every layout, the overflow list included (width 4), adds e_m . f_ij with f_ij of the edge
    # j -> i: the offsets are antisymmetric, so an edge seen from its sender must not flip them.
    g = small_graph(1)
    padded = pg.to_device(pg.pad_graph(g, width=width))
    n_pad, n = padded.node_mask.shape[0], g.n_node
    x = random_x(n_pad, 5, n)
    normals, positions = _guide(n_pad, n)
    guide = feast.edge_guide(jnp.asarray(normals), jnp.asarray(positions), padded)
    params = feast.init_params(jax.random.key(1), 5, 7, m=4, edge_features=feast.n_edge_features(kinds))
    params["e"] = jnp.asarray(np.random.default_rng(2).normal(size=params["e"].shape).astype(np.float32))
    y = jax.jit(feast.feast, static_argnames=("layout", "edge_kinds"))(params, jnp.asarray(x), padded, layout=layout,
                                                                      edge_kinds=kinds, guide=guide)
    # Dense float64: spacing = mean distance to the other neighbours, f_ij from the definitions.
    p = {k: np.asarray(v, np.float64) for k, v in params.items()}
    adjacency = np.zeros((n, n))
    adjacency[g.receivers, g.senders] = 1.0
    pos, nrm = positions[:n].astype(np.float64), normals[:n].astype(np.float64)
    distance = np.linalg.norm(pos[None, :, :] - pos[:, None, :], axis=-1)  # [i, j]
    others = adjacency * (1 - np.eye(n))
    spacing = (others * distance).sum(1) / others.sum(1)
    scale = 0.5 * (spacing[:, None] + spacing[None, :])
    offset = (pos[None, :, :] - pos[:, None, :]) / scale[..., None]  # p_j - p_i
    parts = []
    for kind in kinds:
        if kind == "bilateral":
            parts += [np.sum((nrm[None, :, :] - nrm[:, None, :]) ** 2, -1)[..., None], np.sum(offset ** 2, -1)[..., None]]
        else:
            parts.append(offset)
    logits = ((x[:n] @ p["u"])[:, None, :] + (x[:n] @ p["v"])[None, :, :] + p["c"]
              + np.concatenate(parts, -1) @ p["e"])
    q = np.exp(logits - logits.max(-1, keepdims=True))
    q /= q.sum(-1, keepdims=True)
    summed = np.einsum("ij,ijm,jme->ie", adjacency, q, np.einsum("mde,jd->jme", p["W"], x[:n].astype(np.float64)))
    want = p["b"] + summed / adjacency.sum(1, keepdims=True)
    np.testing.assert_allclose(np.asarray(y[:n]), want, rtol=1e-4, atol=1e-5)
    assert np.all(np.asarray(y[n:]) == 0.0)


def test_bilateral_edge_features_ignore_rotations_and_offsets_ignore_translations():
    g = small_graph(1)
    padded = pg.to_device(pg.pad_graph(g))
    n_pad, n = padded.node_mask.shape[0], g.n_node
    normals, positions = _guide(n_pad, n, seed=3)
    q, _ = np.linalg.qr(np.random.default_rng(4).normal(size=(3, 3)))
    shift = np.array([5.0, -2.0, 1.0], np.float32)
    s, r = padded.senders, padded.receivers

    def features(kinds, normals, positions):
        guide = feast.edge_guide(jnp.asarray(normals, jnp.float32), jnp.asarray(positions, jnp.float32), padded)
        return np.asarray(feast.edge_features(kinds, guide, r, s))

    plain = features(("bilateral",), normals, positions)
    turned = features(("bilateral",), normals @ q.T, positions @ q.T + shift)
    np.testing.assert_allclose(turned, plain, atol=1e-4)
    assert plain[:, 0].max() > 0.5  # the normals differ: the feature is not trivially zero
    offsets = features(("offsets",), normals, positions)
    np.testing.assert_allclose(features(("offsets",), normals, positions + shift), offsets, atol=1e-4)
    # Scaling the positions leaves the offsets in local spacings as they are.
    np.testing.assert_allclose(features(("offsets",), normals, 7.0 * positions), offsets, atol=1e-4)


def test_edge_terms_have_finite_gradients_and_start_as_the_plain_layer():
    g = small_graph(1)
    padded = pg.to_device(pg.pad_graph(g))
    n_pad, n = padded.node_mask.shape[0], g.n_node
    x = jnp.asarray(random_x(n_pad, 3, n))
    normals, positions = _guide(n_pad, n, seed=5)
    normals[1] = normals[0]  # a pair at distance zero: the square's gradient is finite there
    kinds = ("bilateral", "offsets")
    params = feast.init_params(jax.random.key(7), 3, 4, m=3, edge_features=feast.n_edge_features(kinds))
    assert params["e"].shape == (5, 3) and float(jnp.abs(params["e"]).max()) == 0.0
    plain = feast.init_params(jax.random.key(7), 3, 4, m=3)
    assert all(np.array_equal(params[k], plain[k]) for k in plain)

    def f(params, normals, positions):
        guide = feast.edge_guide(normals, positions, padded)
        return jnp.sum(feast.feast(params, x, padded, edge_kinds=kinds, guide=guide) ** 2)

    np.testing.assert_allclose(f(params, jnp.asarray(normals), jnp.asarray(positions)),
                               jnp.sum(feast.feast(plain, x, padded) ** 2), rtol=1e-6)
    grads = jax.grad(f, argnums=(0, 1, 2))({**params, "e": params["e"] + 0.5}, jnp.asarray(normals),
                                           jnp.asarray(positions))
    leaves = jax.tree_util.tree_leaves(grads)
    assert all(np.isfinite(np.asarray(a)).all() for a in leaves)
    assert float(jnp.abs(grads[0]["e"]).max()) > 0.0
    with pytest.raises(ValueError, match="EdgeGuide"):
        feast.feast(params, x, padded, edge_kinds=kinds)
    with pytest.raises(ValueError, match=r"params\['e'\] of shape \(5, 3\), got None"):
        feast.feast(plain, x, padded, edge_kinds=kinds, guide=feast.edge_guide(jnp.asarray(normals), jnp.asarray(positions), padded))
    with pytest.raises(ValueError, match="unknown edge feature kinds"):
        feast.n_edge_features(("angles",))


def _dense_spacing_and_features(g, normals, positions):
    """Float64 ``[i, j, 2]`` bilateral features (|n_i - n_j|^2, |p_i - p_j|^2 / s_ij^2) and the
    adjacency, from the definitions (spacing: mean distance to the other neighbours)."""
    n = g.n_node
    adjacency = np.zeros((n, n))
    adjacency[g.receivers, g.senders] = 1.0
    pos, nrm = positions[:n].astype(np.float64), normals[:n].astype(np.float64)
    distance = np.linalg.norm(pos[None, :, :] - pos[:, None, :], axis=-1)
    others = adjacency * (1 - np.eye(n))
    spacing = (others * distance).sum(1) / others.sum(1)
    scale = 0.5 * (spacing[:, None] + spacing[None, :])
    f = np.stack([np.sum((nrm[None] - nrm[:, None]) ** 2, -1), (distance / scale) ** 2], -1)
    return adjacency, f


@pytest.mark.parametrize("kinds", [(), ("bilateral", "offsets")])
@pytest.mark.parametrize("layout, width", TABLE_WIDTHS)
def test_neighbour_weights_match_a_dense_weighted_mean(kinds, layout, width):
    # y_i = b + sum_m W_m sum_j q_ijm w_ijm x_j / sum_j w_ijm, w_ijm = exp(-g r_m . f_ij), in every
    # layout and through the overflow list (width 4), with and without edge terms in the logits.
    g = small_graph(1)
    padded = pg.to_device(pg.pad_graph(g, width=width))
    n_pad, n = padded.node_mask.shape[0], g.n_node
    x = random_x(n_pad, 5, n, seed=3)
    normals, positions = _guide(n_pad, n, seed=4)
    guide = feast.edge_guide(jnp.asarray(normals), jnp.asarray(positions), padded)
    params = feast.init_params(jax.random.key(2), 5, 7, m=4, edge_features=feast.n_edge_features(kinds),
                               neighbour_weights=True)
    rng = np.random.default_rng(5)
    params["r"] = jnp.asarray(rng.uniform(-0.2, 0.6, size=(2, 4)).astype(np.float32))
    if kinds:
        params["e"] = jnp.asarray(rng.normal(size=params["e"].shape).astype(np.float32))
    y = jax.jit(feast.feast, static_argnames=("layout", "edge_kinds", "neighbour_weights"))(
        params, jnp.asarray(x), padded, layout=layout, edge_kinds=kinds, guide=guide, neighbour_weights=True)
    p = {k: np.asarray(v, np.float64) for k, v in params.items()}
    adjacency, f = _dense_spacing_and_features(g, normals, positions)
    logits = (x[:n] @ p["u"])[:, None, :] + (x[:n] @ p["v"])[None, :, :] + p["c"]
    if kinds:
        pos = positions[:n].astype(np.float64)
        distance = np.sqrt(f[..., 1])  # in local spacings
        direction = pos[None, :, :] - pos[:, None, :]
        length = np.linalg.norm(direction, axis=-1)
        offset = direction * np.divide(distance, length, out=np.zeros_like(length), where=length > 0)[..., None]
        logits = logits + np.concatenate([f, offset], -1) @ p["e"]
    q = np.exp(logits - logits.max(-1, keepdims=True))
    q /= q.sum(-1, keepdims=True)
    w = np.exp(-feast.NEIGHBOUR_WEIGHT_GAIN * (f @ p["r"])) * adjacency[..., None]  # [i, j, m]
    w /= w.sum(1, keepdims=True)
    want = p["b"] + np.einsum("ijm,jme->ie", q * w, np.einsum("mde,jd->jme", p["W"], x[:n].astype(np.float64)))
    np.testing.assert_allclose(np.asarray(y[:n]), want, rtol=1e-4, atol=1e-5)
    assert np.all(np.asarray(y[n:]) == 0.0)
    # The weights matter: the plain mean of the same layer is far from it.
    plain = feast.feast({k: v for k, v in params.items() if k != "r"}, jnp.asarray(x), padded, layout=layout,
                        edge_kinds=kinds, guide=guide)
    assert float(jnp.max(jnp.abs(plain[:n] - y[:n]))) > 1e-2


def test_neighbour_weights_start_as_the_paper_layer_and_learn_from_finite_gradients():
    g = small_graph(1)
    padded = pg.to_device(pg.pad_graph(g))
    n_pad, n = padded.node_mask.shape[0], g.n_node
    x = jnp.asarray(random_x(n_pad, 3, n, seed=6))
    normals, positions = _guide(n_pad, n, seed=7)
    normals[1] = normals[0]  # a pair of equal normals: the feature's square has a finite gradient there
    params = feast.init_params(jax.random.key(8), 3, 4, m=3, neighbour_weights=True)
    plain = feast.init_params(jax.random.key(8), 3, 4, m=3)
    assert params["r"].shape == (2, 3) and float(jnp.abs(params["r"]).max()) == 0.0
    assert all(np.array_equal(params[k], plain[k]) for k in plain)
    assert feast.n_params(3, 4, 3, neighbour_weights=True) == feast.n_params(3, 4, 3) + 6

    def f(params, normals, positions):
        guide = feast.edge_guide(normals, positions, padded)
        return jnp.sum(feast.feast(params, x, padded, guide=guide, neighbour_weights=True) ** 2)

    start = f(params, jnp.asarray(normals), jnp.asarray(positions))
    np.testing.assert_allclose(start, jnp.sum(feast.feast(plain, x, padded) ** 2), rtol=1e-5)
    # At r = 0 the weights' gradient is the covariance of each edge's features with its term: not zero.
    grads = jax.grad(f, argnums=(0, 1, 2))(params, jnp.asarray(normals), jnp.asarray(positions))
    assert all(np.isfinite(np.asarray(a)).all() for a in jax.tree_util.tree_leaves(grads))
    assert float(jnp.abs(grads[0]["r"]).min()) > 0.0
    # A very negative r (weights of e^30 against the self-loop's 1) stays finite.
    loud = {**params, "r": jnp.full((2, 3), -1e3)}
    assert np.isfinite(np.asarray(jax.grad(f)(loud, jnp.asarray(normals), jnp.asarray(positions))["r"])).all()
    with pytest.raises(ValueError, match="EdgeGuide"):
        feast.feast(params, x, padded, neighbour_weights=True)
    with pytest.raises(ValueError, match=r"params\['r'\] of shape \(2, 3\), got None"):
        feast.feast(plain, x, padded, neighbour_weights=True,
                    guide=feast.edge_guide(jnp.asarray(normals), jnp.asarray(positions), padded))


def test_neighbour_weights_pick_out_one_side_of_a_crease():
    # Two sides of a crease: a large range weight averages x over the receiver's own side only.
    g = small_graph(1)
    padded = pg.to_device(pg.pad_graph(g))
    n_pad, n = padded.node_mask.shape[0], g.n_node
    positions = np.zeros((n_pad, 3), np.float32)
    positions[:n] = np.random.default_rng(9).normal(size=(n, 3))
    side = np.zeros(n_pad, bool)
    side[:n] = positions[:n, 0] > 0
    normals = np.zeros((n_pad, 3), np.float32)
    normals[:n] = np.where(side[:n, None], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    x = np.zeros((n_pad, 1), np.float32)
    x[:n, 0] = side[:n]
    params = feast.init_params(jax.random.key(0), 1, 1, m=1, bias_std=0.0, neighbour_weights=True)
    params = {**params, "W": jnp.ones((1, 1, 1)), "r": jnp.asarray([[10.0], [0.0]])}
    guide = feast.edge_guide(jnp.asarray(normals), jnp.asarray(positions), padded)
    y = np.asarray(feast.feast(params, jnp.asarray(x), padded, guide=guide, neighbour_weights=True))[:n, 0]
    mixed = np.asarray(feast.feast({k: v for k, v in params.items() if k != "r"}, jnp.asarray(x), padded))[:n, 0]
    np.testing.assert_allclose(y, side[:n].astype(np.float32), atol=1e-6)
    assert np.any((mixed > 0.05) & (mixed < 0.95))  # the plain mean mixes the sides where they meet


@pytest.mark.parametrize("layout", ["aggregate_first", "transform_first"])
def test_neighbour_weight_gradients_float64(layout):
    # Against finite differences, through the normalisation and the guide's normals and positions.
    g = pg.pad_graph(small_graph(0))
    with jax.enable_x64(True):
        graph = pg.to_device(g)
        n_pad = graph.node_mask.shape[0]
        x = jnp.asarray(random_x(n_pad, 3, 20), jnp.float64)
        normals, positions = (jnp.asarray(a, jnp.float64) for a in _guide(n_pad, 20, seed=11))
        params = feast.init_params(jax.random.key(7), 3, 4, m=3, neighbour_weights=True)
        params = jax.tree_util.tree_map(lambda a: jnp.asarray(a, jnp.float64), params)
        params["r"] = jnp.asarray(np.random.default_rng(12).uniform(0.0, 0.3, size=(2, 3)))

        @jax.jit
        def f(params, normals, positions):
            guide = feast.edge_guide(normals, positions, graph)
            return feast.feast(params, x, graph, layout=layout, guide=guide, neighbour_weights=True)

        check_grads(f, (params, normals, positions), order=1, modes=("rev",), atol=1e-5, rtol=1e-5)
