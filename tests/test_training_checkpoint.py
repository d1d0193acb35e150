"""``jaxdenoise.training.checkpoint``: a run's whole state saved and restored exactly, what a
checkpoint says of its run (a new run started from saved parameters: test_training_graft)."""

import jax
import numpy as np
import pytest

from jaxdenoise import weights
from jaxdenoise.training import checkpoint
from jaxdenoise.training.config import config_to_dict
from tests.helpers import TINY, noisy_sphere_example, leaves_equal, tiny_train_config


@pytest.fixture(scope="module")
def example():
    return noisy_sphere_example()


def test_a_checkpoint_restores_params_optimiser_step_generator_and_history_exactly(tmp_path):
    config = tiny_train_config()
    state = checkpoint.init_state(config)
    # Move everything away from its initial value (in numpy: no program to compile).
    state.params = jax.tree_util.tree_map(lambda a: np.asarray(a) + 0.5, state.params)
    state.opt_state = jax.tree_util.tree_map(lambda a: np.asarray(a) + 1, state.opt_state)
    state.step, state.history = 3, [{"step": 3, "loss": 12.5, "mesh": "ico"}]
    state.rng.integers(10, size=7)
    path = checkpoint.save_checkpoint(tmp_path / "run" / "checkpoint.msgpack", state, config)
    assert path.is_file() and not path.with_name(path.name + ".tmp").exists()
    fresh = checkpoint.init_state(config)
    restored, saved_config = checkpoint.load_checkpoint(path, fresh)
    assert saved_config == config_to_dict(config)
    assert restored.step == 3 and restored.history == state.history
    assert leaves_equal(restored.params, state.params) and leaves_equal(restored.opt_state, state.opt_state)
    assert not leaves_equal(restored.params, fresh.params) and not leaves_equal(restored.opt_state, fresh.opt_state)
    assert jax.tree_util.tree_structure(restored.opt_state) == jax.tree_util.tree_structure(fresh.opt_state)
    # The generator continues where it stopped.
    np.testing.assert_array_equal(restored.rng.integers(2**31, size=5), state.rng.integers(2**31, size=5))


def test_the_initial_state_follows_the_seed_and_its_generator_the_example_seed():
    base = tiny_train_config(seed=3)
    later = base.replace(example_seed=4)
    assert leaves_equal(checkpoint.init_state(base).params, checkpoint.init_state(later).params)
    assert checkpoint.init_state(base).rng.integers(2**31) != checkpoint.init_state(later).rng.integers(2**31)
    assert not leaves_equal(checkpoint.init_state(base).params, checkpoint.init_state(base.replace(seed=4)).params)


def test_saved_run_and_load_network_read_checkpoints_model_files_and_the_bundled_model(tmp_path):
    config = tiny_train_config(steps=5, network=TINY.replace(frame="principal_axes"))
    state = checkpoint.init_state(config)
    state.step, state.history = 2, [{"step": 1, "loss": 3.0}, {"step": 2, "loss": 2.0}]
    path = checkpoint.save_checkpoint(tmp_path / "checkpoint.msgpack", state, config)
    run = checkpoint.read_saved_run(path)
    assert run.network == config.network and run.step == 2 and run.history == state.history
    assert run.config["steps"] == 5 and leaves_equal(run.params, state.params)
    params, network, description = checkpoint.load_network(path)
    assert network == config.network and leaves_equal(params, state.params)
    assert description == f"checkpoint {path} at step 2"
    model = weights.save_model(tmp_path / "model.msgpack", state.params, config.network)
    params, network, description = checkpoint.load_network(model)
    assert network == config.network and leaves_equal(params, state.params) and description == f"model {model}"
    if weights.bundled_bytes() is not None:
        params, network, description = checkpoint.load_network()
        assert network == weights.bundled_model()[1] and "bundled" in description


def test_a_checkpoint_of_a_retired_network_option_is_refused_by_name(tmp_path):
    import json

    from flax import serialization

    config = tiny_train_config()
    path = checkpoint.save_checkpoint(tmp_path / "checkpoint.msgpack", checkpoint.init_state(config), config)
    payload = serialization.msgpack_restore(path.read_bytes())
    saved = json.loads(payload["config"])
    saved["network"]["prefilter"] = "bilateral"
    payload["config"] = json.dumps(saved)
    with pytest.raises(ValueError, match="retired network option prefilter"):
        checkpoint.saved_run(payload, "old.msgpack")
