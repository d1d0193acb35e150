"""Batches of patches: the concatenated graph is each patch's graph, the batch loss the mean over
all sampled faces, and batch 1 trains exactly as before the batches existed."""

import io
import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import trimesh

from jaxdenoise import unet
from jaxdenoise.training import TrainConfig, train, training_mesh
from jaxdenoise.training import batch as batches
from jaxdenoise.training.examples import ExampleSource
from jaxdenoise.training.losses import loss_fn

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
    together = batches.batch_loss(params, batches.stack([group]), network, sign_flips=True)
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
    with pytest.raises(ValueError, match="loss='angle' only"):
        _config(batch=2, loss="chamfer")
    with pytest.raises(ValueError, match="spacing is a mean over the whole graph"):
        _config(batch=2, network=TINY.replace(filter_blend=1, blend_bilateral=1))
