"""``experiments.average_models``: the mean of model files, and what it refuses."""

import jax
import numpy as np
import pytest

from experiments import average_models
from jaxdenoise import unet, weights

NETWORK = unet.UNetConfig(widths=(4, 4, 4), head_width=8)


def test_the_average_is_the_leafwise_mean_and_is_written_as_a_model_file(tmp_path):
    paths = []
    for seed in range(3):
        paths.append(str(weights.save_model(tmp_path / f"{seed}.msgpack",
                                            unet.init_params(jax.random.key(seed), NETWORK), NETWORK)))
    out = tmp_path / "mean.msgpack"
    assert average_models.main([str(out), *paths]) == 0
    mean, network = weights.load_model(out)
    assert network == NETWORK
    leaves = [jax.tree_util.tree_leaves(weights.load_model(p)[0]) for p in paths]
    for got, *parts in zip(jax.tree_util.tree_leaves(mean), *leaves):
        assert np.asarray(got).dtype == np.asarray(parts[0]).dtype
        np.testing.assert_allclose(got, (np.asarray(parts[0]) + parts[1] + parts[2]) / 3, rtol=1e-6, atol=1e-7)
    # Two copies of one model average to that model exactly.
    same, _ = average_models.average([weights.load_model(paths[0])] * 2)
    for got, want in zip(jax.tree_util.tree_leaves(same), leaves[0]):
        np.testing.assert_array_equal(got, want)


def test_models_of_other_networks_or_too_few_are_refused(tmp_path, capsys):
    one = weights.save_model(tmp_path / "a.msgpack", unet.init_params(jax.random.key(0), NETWORK), NETWORK)
    wider_network = unet.UNetConfig(widths=(4, 4, 8), head_width=8)
    wider = weights.save_model(tmp_path / "b.msgpack", unet.init_params(jax.random.key(0), wider_network),
                               wider_network)
    for models, message in (([one, wider], "model 2 has network"), ([one], "at least two"),
                            ([one, tmp_path / "missing.msgpack"], "missing.msgpack")):
        with pytest.raises(SystemExit):
            average_models.main([str(tmp_path / "out.msgpack"), *map(str, models)])
        assert message in capsys.readouterr().err
    assert not (tmp_path / "out.msgpack").exists()
