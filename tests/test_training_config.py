"""``jaxdenoise.training.config``: what a run accepts and refuses, and its JSON form."""

import json

import pytest

from jaxdenoise import unet
from jaxdenoise.training.config import LOSSES, TrainConfig, config_from_dict, config_to_dict
from tests.helpers import TINY, tiny_train_config

FRAMED = TINY.replace(frame="principal_axes")


@pytest.mark.parametrize("changes, message", [
    (dict(sharp_fraction=1.5), "sharp_fraction must lie in"),
    (dict(sharp_angle=-5.0), "sharp_angle must lie in"),
    (dict(accumulate=0), "accumulate must be at least 1"),
    (dict(schedule="linear"), "schedule must be"),
    (dict(example_seed=-1), "example_seed must be a non-negative integer, got -1"),
    (dict(seed=1.5), "seed must be a non-negative integer, got 1.5"),
    (dict(noise_kind="pink"), "unknown noise_kind 'pink'"),
    (dict(loss="l2"), "unknown loss 'l2'"),
    (dict(loss="chamfer_multiscale"), "multi_scale=True"),
    (dict(loss="chamfer_multiscale", network=TINY.replace(multi_scale=True), multiscale_iterations=(5, 5)),
     "multiscale_iterations needs 3 counts"),
    (dict(chamfer_target="faces"), "chamfer_target must be"),
    (dict(vertex_solver="newton"), "vertex_solver must be"),
    (dict(vertex_solver="implicit"), "implemented for loss='chamfer' only"),
    (dict(frame_sign_flips=True), "needs network.frame='principal_axes'"),
    (dict(network=FRAMED, frame_sign_flips=True, loss="chamfer"), "angle loss only"),
    (dict(network=FRAMED, frame_sign_flips="yes"), "frame_sign_flips must be True or False"),
])
def test_a_run_that_cannot_work_is_refused_by_name(changes, message):
    with pytest.raises(ValueError, match=message):
        tiny_train_config(**changes)


def test_the_loss_decides_whether_the_run_is_unregistered_and_example_seed_the_steps_seed():
    assert LOSSES == ("angle", "chamfer", "chamfer_multiscale")
    assert not TrainConfig().unregistered
    assert TrainConfig(loss="chamfer").unregistered
    assert TrainConfig(loss="chamfer_multiscale", network=TINY.replace(multi_scale=True)).unregistered
    assert TrainConfig(seed=3).steps_seed == 3 and TrainConfig(seed=3, example_seed=8).steps_seed == 8
    # Valid runs of each kind are accepted (the refusals above are not blanket ones).
    TrainConfig(network=FRAMED, frame_sign_flips=True)
    TrainConfig(loss="chamfer", vertex_solver="implicit")


def test_config_round_trips_through_json():
    config = tiny_train_config(levels=("n2",), multiscale_iterations=(4, 3, 2), example_seed=5,
                               network=FRAMED.replace(filter_blend=2))
    saved = json.loads(json.dumps(config_to_dict(config)))
    assert saved["network"]["widths"] == [8, 16, 16] and saved["levels"] == ["n2"]
    restored = config_from_dict(saved)
    assert restored == config and hash(restored) == hash(config)  # tuples again, so hashable


def test_a_saved_config_without_newer_keys_takes_their_defaults():
    saved = config_to_dict(tiny_train_config(steps=7))
    del saved["frame_sign_flips"], saved["init_from"], saved["network"]["frame"]
    restored = config_from_dict(saved)
    assert restored.steps == 7 and restored.frame_sign_flips is False and restored.network.frame == "none"


def test_a_saved_config_with_unknown_or_retired_options_is_refused_by_name():
    saved = config_to_dict(tiny_train_config())
    with pytest.raises(ValueError, match="run.json has unknown training options: prefilter_passes"):
        config_from_dict({**saved, "prefilter_passes": 2}, "run.json")
    # The network's retired fields are read at their neutral values only.
    neutral = {**saved, "network": {**saved["network"], **unet.RETIRED_FIELDS}}
    assert config_from_dict(neutral).network == TINY
    local = {**saved, "network": {**saved["network"], "frame_rings": 2}}
    with pytest.raises(ValueError, match="run.json uses the retired network option frame_rings"):
        config_from_dict(local, "run.json")
