"""Batches of patches: the concatenated graph is each patch's graph, the batch loss the mean over
all sampled faces (the Chamfer loss: over the patches), the bilateral blend per patch, and batch 1
trains exactly as before the batches existed."""

import io
import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import trimesh

from jaxdenoise import blend_bases, unet
from jaxdenoise.training import TrainConfig, train, training_mesh
from jaxdenoise.training import batch as batches
from jaxdenoise.training.examples import ExampleSource
from jaxdenoise.training.losses import chamfer_loss_fn, device_arrays, loss_fn

TINY = unet.UNetConfig(m=4, widths=(8, 16, 16), head_width=32)
FIXTURE = Path(__file__).parent / "fixtures" / "batch1_run.json"


def _config(**changes):
    base = TrainConfig(steps=3, learning_rate=1e-2, patch_faces=800, sampled_faces=128, pool_size=2,
                       validation_every=0, log_every=100, network=TINY)
    return base.replace(**changes)


@pytest.fixture(scope="module")
def ico():
    return training_mesh("ico", trimesh.creation.icosphere(3))  # 1280 faces: 800-face patches


@pytest.fixture(scope="module")
def two_examples(ico):
    source = ExampleSource([ico], _config())
    return [source.build(0), source.build(1)]


def test_concatenated_levels_are_the_patches_shifted_with_the_padding_node_last(two_examples):
    hierarchies = [batches.host_hierarchy(e) for e in two_examples]
    sizes = batches.padded_sizes(batches.real_sizes(hierarchies))
    _, _, h, patch, offsets = batches.concatenate(two_examples, sizes)
    for level, g in enumerate(h.graphs):
        pad = g.node_mask.shape[0] - 1
        n = [int(np.count_nonzero(np.asarray(x.graphs[level].node_mask))) for x in hierarchies]
        assert int(g.node_mask.sum()) == sum(n) and not g.node_mask[pad]
        assert np.all(np.diff(g.receivers) >= 0)
        # Real edges stay inside their patch; padding edges and empty slots point at the last node.
        real = g.receivers < sum(n)
        assert np.all((g.senders[real] < n[0]) == (g.receivers[real] < n[0]))
        assert np.all(g.senders[~real] == pad) and np.all(g.receivers[~real] == pad)
        own = np.asarray(hierarchies[1].graphs[level].senders)
        m = int(np.count_nonzero(np.asarray(hierarchies[1].graphs[level].receivers) < n[1]))
        np.testing.assert_array_equal(g.senders[real][-m:], own[:m] + n[0])
        assert np.all((g.neighbours < sum(n)) | (g.neighbours == pad))
        # edge_slots name, for edge j -> i, the slot of i in row j.
        k = g.neighbours.shape[1]
        fits = real & (g.edge_slots != pad * k)
        np.testing.assert_array_equal(g.neighbours.reshape(-1)[g.edge_slots[fits]], g.receivers[fits])
    for level, c in enumerate(h.clusters):
        coarse_pad = h.graphs[level + 1].node_mask.shape[0] - 1
        assert np.all(c[~h.graphs[level].node_mask] == coarse_pad)
    assert offsets.tolist()[0] == 0 and np.all(patch[offsets[1]:int(h.graphs[0].node_mask.sum())] == 1)


def test_batch_loss_is_the_mean_of_each_patch_alone_in_its_own_frame_and_sign_choice(two_examples):
    network = TINY.replace(frame="principal_axes")
    config = _config(network=network, frame_sign_flips=True, batch=2)
    params = unet.init_params(jax.random.key(0), network)
    hierarchies = [batches.host_hierarchy(e) for e in two_examples]
    sizes = batches.padded_sizes(batches.real_sizes(hierarchies))
    group = batches.make_group(two_examples, config, np.random.default_rng(3), sizes)
    together = batches.batch_loss(params, batches.stack([group]), config)
    k, first = config.sampled_faces, int(np.count_nonzero(np.asarray(two_examples[0].hierarchy.graphs[0].node_mask)))
    alone = []
    for b, (e, offset) in enumerate(zip(two_examples, (0, first))):
        rows = group.rows[b * k:(b + 1) * k] - offset
        alone.append(loss_fn(params, jnp.asarray(e.features), e.hierarchy, jnp.asarray(group.rotations[b]),
                             jnp.asarray(rows), jnp.asarray(e.targets[rows]), jnp.asarray(group.weights[b * k:(b + 1) * k]),
                             network, sign_flips=True))
    assert float(alone[0]) != pytest.approx(float(alone[1]), rel=1e-3)  # two different patches
    np.testing.assert_allclose(float(together), np.mean([float(a) for a in alone]), rtol=1e-5)


def test_batch_one_trains_as_before_batches_existed(ico):
    # Recorded with the single-example step before TrainConfig.batch was added.
    recorded = json.loads(FIXTURE.read_text())
    result = train(_config(), [ico], stream=io.StringIO())
    np.testing.assert_allclose([h["loss"] for h in result.history], recorded["losses"], rtol=1e-6)
    leaves = {jax.tree_util.keystr(p): np.asarray(v) for p, v in jax.tree_util.tree_flatten_with_path(result.params)[0]}
    assert set(leaves) == set(recorded["leaves"])
    for name, saved in recorded["leaves"].items():
        np.testing.assert_allclose(leaves[name].ravel()[:3], saved["first"], rtol=1e-5, atol=1e-7, err_msg=name)
        np.testing.assert_allclose(np.sum(np.abs(leaves[name]), dtype=np.float64), saved["abs_sum"], rtol=1e-5,
                                   err_msg=name)


def test_batches_that_cannot_work_are_refused():
    with pytest.raises(ValueError, match="batch must be a whole number"):
        _config(batch=0)
    with pytest.raises(ValueError, match="not 'chamfer_multiscale'"):
        _config(batch=2, loss="chamfer_multiscale", network=TINY.replace(multi_scale=True))


def _sizes(examples):
    return batches.padded_sizes(batches.real_sizes([batches.host_hierarchy(e) for e in examples]))


def test_bilateral_blend_of_a_batch_is_each_patch_alone(two_examples):
    # The second patch spread out three times, so that a spacing shared over the batch (the
    # whole-graph mean) would change both patches' bases.
    spread = [two_examples[0], two_examples[1]._replace(features=two_examples[1].features * np.array([1, 1, 1, 3, 3, 3],
                                                                                                      np.float32))]
    network = TINY.replace(filter_blend=1, blend_bilateral=2)
    params = unet.init_params(jax.random.key(1), network)
    features, _, hierarchy, patch, offsets = batches.concatenate(spread, _sizes(spread))
    features, hierarchy, patch = jnp.asarray(features), jax.tree_util.tree_map(jnp.asarray, hierarchy), jnp.asarray(patch)
    g0 = hierarchy.graphs[0]
    bases = np.asarray(blend_bases.blending_normals(features, g0, network, patch))
    mixed = np.asarray(blend_bases.blending_normals(features, g0, network))
    together = np.asarray(unet.apply(params, features, hierarchy, network, patch=patch))
    for e, offset in zip(spread, offsets):
        n = int(np.count_nonzero(np.asarray(e.hierarchy.graphs[0].node_mask)))
        rows = slice(offset, offset + n)
        alone = np.asarray(blend_bases.blending_normals(jnp.asarray(e.features), e.hierarchy.graphs[0], network))[:n]
        np.testing.assert_allclose(bases[rows], alone, atol=2e-5)
        assert np.abs(mixed[rows] - alone).max() > 1e-2  # the whole-graph spacing mixes them
        alone = np.asarray(unet.apply(params, jnp.asarray(e.features), e.hierarchy, network))[:n]
        np.testing.assert_allclose(together[rows], alone, atol=2e-5)


def test_chamfer_batch_loss_and_gradient_are_the_mean_of_each_patch_alone():
    # Each patch in its own principal axes, its own rotation and its own sampled queries.
    network = TINY.replace(frame="principal_axes")
    config = _config(loss="chamfer", batch=2, network=network, chamfer_target="vertices", chamfer_samples=64,
                     vertex_iterations=4, patch_faces=200)
    source = ExampleSource([training_mesh("ico", trimesh.creation.icosphere(2))], config)  # 320 faces
    # Two patches of one padded signature, so that the single-patch reference compiles once.
    first = source.build(0)
    examples = [first, next(e for e in map(source.build, range(1, 20)) if e.signature == first.signature)]
    params = unet.init_params(jax.random.key(2), network)
    group = batches.make_group(examples, config, np.random.default_rng(5), _sizes(examples))
    assert group.unregistered.vertices.shape[0] == 2
    together, grad_together = jax.jit(jax.value_and_grad(batches.batch_loss), static_argnums=2)(
        params, batches.stack([group]), config)
    options = dict(network=network, loss="chamfer", samples=config.chamfer_samples,
                   iterations=config.vertex_iterations, multiscale_iterations=config.multiscale_iterations)
    reference = jax.jit(jax.value_and_grad(lambda *a: chamfer_loss_fn(*a, **options)))
    alone = [reference(params, jnp.asarray(e.features), e.hierarchy, jnp.asarray(group.rotations[b]),
                       device_arrays(e.unregistered), jnp.asarray(group.seeds[b])) for b, e in enumerate(examples)]
    values = [float(value) for value, _ in alone]
    assert values[0] != pytest.approx(values[1], rel=1e-2)  # two different patches
    np.testing.assert_allclose(float(together), np.mean(values), rtol=1e-5)
    mean_grad = jax.tree_util.tree_map(lambda a, b: (a + b) / 2, alone[0][1], alone[1][1])
    for (path, a), b in zip(jax.tree_util.tree_leaves_with_path(grad_together), jax.tree_util.tree_leaves(mean_grad)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-3, atol=1e-6,
                                   err_msg=jax.tree_util.keystr(path))
