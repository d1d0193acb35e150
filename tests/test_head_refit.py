"""bench_head_refit's cache: what the head sees and the clean normals in its frame reproduce the
network's own error on the cached rows, so that a refit starts exactly where the model is."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import trimesh

from benchmarks import bench_head_refit
from jaxdenoise import frame as frames
from jaxdenoise import noise, train, unet

CONFIG = unet.UNetConfig(widths=(8, 16, 16), head_width=32, m=4, frame="principal_axes", head_sees_normal=True,
                         filter_blend=2, blend_bilateral=1, weight_init="he")


@pytest.fixture(scope="module")
def example():
    box = trimesh.creation.box(extents=(1.0, 2.0, 3.0)).subdivide().subdivide()
    rng = np.random.default_rng(0)
    offset = noise.displacements(box.vertices, box.faces, noise.level_strength("n2"), "normal", rng)
    return train.make_example(box.vertices + offset, box.vertices, box.faces, name="box", level="n2")


@pytest.fixture(scope="module")
def params():
    params = unet.init_params(jax.random.key(1), CONFIG)
    blend = params["head0"]["blend"]
    params["head0"]["blend"] = {"w": blend["w"], "b": blend["b"] + 0.5}  # the blend counts
    return params


def test_cached_rows_give_the_networks_own_angles_in_every_sign_choice(example, params):
    rows = example.valid[::3]
    flips = frames.AXIS_SIGNS
    cached = bench_head_refit.head_rows(params, CONFIG, [example] * len(flips), lambda e: rows, flips)
    assert len(cached) == len(flips) * len(rows) and list(cached.sizes) == [len(rows)] * len(flips)
    angles = np.asarray(bench_head_refit.make_angles(CONFIG)(params["head0"], cached.inputs, cached.bases,
                                                             cached.targets)).reshape(len(flips), len(rows))
    apply = jax.jit(unet.apply, static_argnums=3)
    for flip, cached_angles in zip(flips, angles):
        normals = apply(params, jnp.asarray(example.features), example.hierarchy, CONFIG, frame_rotation=jnp.asarray(flip))
        expected = np.asarray(train.angle_degrees(normals[rows], jnp.asarray(example.targets[rows])))
        np.testing.assert_allclose(cached_angles, expected, atol=2e-3)
    assert angles.mean() > 1.0  # a random network: the check is not of zeros
    # The sign choices see different inputs, so the check covers the frame, not one choice.
    assert np.max(np.abs(angles[0] - angles[1])) > 0.1


def test_per_example_means_split_the_rows_by_example():
    means = bench_head_refit.per_example_means(np.array([1.0, 3.0, 10.0, 20.0, 30.0]), np.array([2, 3]))
    np.testing.assert_allclose(means, [2.0, 20.0])


@pytest.mark.parametrize("option", ["--examples", "--steps", "--batch"])
def test_counts_below_one_are_refused(option, capsys):
    with pytest.raises(SystemExit) as stop:
        bench_head_refit.main([option, "0"])
    assert stop.value.code == 2
    assert option in capsys.readouterr().err
