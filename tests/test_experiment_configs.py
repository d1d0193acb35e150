"""experiments.configs: configurations found by module, any field changed with --set PATH=VALUE,
and the bundled model's stages tied to its committed checkpoint."""

import dataclasses

import pytest

from experiments import configs
from experiments.configs import bundled
from jaxdenoise import training

CHECKPOINT = configs.Path(__file__).resolve().parent.parent / "experiments" / "checkpoints" / "bundled" / "checkpoint.msgpack"


def test_every_module_of_the_folder_is_a_configuration():
    assert configs.names() == ["bundled", "cascade", "default", "paper", "scans", "test", "unregistered"]
    for name in configs.names():
        assert isinstance(configs.get_config(name), configs.ExperimentConfig)
    with pytest.raises(ValueError, match="unknown configuration 'nope'; expected one of bundled, cascade, default"):
        configs.get_config("nope")


def test_set_reaches_any_field_at_any_depth_with_its_type():
    c = configs.get_config("test")
    for assignment in ("train.steps=7", "train.learning_rate=3e-4", "train.network.frame=principal_axes",
                       "train.network.head_sees_normal=true", "test_levels=n1,n3", "train.example_seed=5",
                       "train.multiscale_iterations=2,2,60", "data=none"):
        c = configs.override(c, assignment)
    assert (c.train.steps, c.train.learning_rate, c.train.network.frame) == (7, 3e-4, "principal_axes")
    assert c.train.network.head_sees_normal is True and c.test_levels == ("n1", "n3")
    assert c.train.example_seed == 5 and c.train.multiscale_iterations == (2, 2, 60) and c.data is None
    # The config's own checks still run on the result.
    with pytest.raises(ValueError, match="frame must be one of"):
        configs.override(c, "train.network.frame=sideways")


@pytest.mark.parametrize("assignment, message", [
    ("train.steps", "needs PATH=VALUE"),
    ("train.stepz=3", "TrainConfig has no field 'stepz'"),
    ("train.steps=many", "not a value of type int"),
    ("train.steps.x=1", "steps is not a group of fields"),
    ("train.network.head_sees_normal=maybe", "not a value of type bool"),
])
def test_set_refuses_what_it_cannot_apply_naming_the_path(assignment, message):
    with pytest.raises(ValueError, match=message):
        configs.override(configs.get_config("test"), assignment)


def test_fields_that_must_agree_change_together_and_a_later_set_of_one_path_wins():
    base = configs.get_config("test")
    # One at a time, either change leaves a network whose inputs do not add up.
    with pytest.raises(ValueError, match="in_features"):
        configs.override(base, "train.network.noise_channel=true")
    both = configs.override_all(base, ["train.network.noise_channel=true", "train.network.in_features=7",
                                       "train.steps=3", "train.steps=5"])
    assert both.train.network.noise_channel and both.train.network.in_features == 7 and both.train.steps == 5
    assert both.train.network.replace(noise_channel=False, in_features=6) == base.train.network
    assert configs.override_all(base, []) == base


def test_command_line_set_is_applied_after_the_named_config():
    import argparse

    parser = argparse.ArgumentParser()
    configs.add_common_arguments(parser, workdir="runs/x")
    args = parser.parse_args(["--config", "test", "--set", "train.steps=3", "--set", "train.seed=4"])
    config = configs.config_from_arguments(args)
    assert (config.train.steps, config.train.seed) == (3, 4)


@pytest.mark.skipif(not CHECKPOINT.is_file(), reason="the bundled checkpoint is not in this checkout")
def test_the_last_bundled_stage_is_the_configuration_its_checkpoint_recorded():
    run = training.read_saved_run(CHECKPOINT)
    saved = training.config_to_dict(training.config_from_dict(run.config))
    assert training.config_to_dict(bundled.get_config().train) == saved
    assert run.step == bundled.STAGES[-1][1]


def test_stages_chain_their_parameters_and_refuse_unknown_names():
    first, second = bundled.stage_config("he_init").train, bundled.stage_config("he_cosine").train
    assert first.init_from is None and first.schedule == "constant"
    assert second.init_from == "experiments/checkpoints/he_init/model.msgpack" and second.schedule == "cosine"
    assert dataclasses.replace(bundled.get_config().train.network) == bundled.NETWORK
    with pytest.raises(ValueError, match="unknown stage 'he_zz'"):
        bundled.stage_config("he_zz")
