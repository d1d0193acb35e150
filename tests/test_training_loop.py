"""``jaxdenoise.training.loop``: train() resumes exactly, starts from saved parameters, validates,
refuses a checkpoint of another run, and reports progress."""

import io
import json
import shutil

import pytest
import trimesh

from jaxdenoise.training.checkpoint import init_state, read_saved_run
from jaxdenoise.training.examples import training_mesh
from jaxdenoise.training.loop import Progress, train
from tests.helpers import TINY, leaves_equal, tiny_train_config

# The tests below share one compiled step, test_training_losses's too.
CONFIG = tiny_train_config()


@pytest.fixture(scope="module")
def ico():
    return training_mesh("ico", trimesh.creation.icosphere(3))  # 1280 faces


@pytest.fixture(scope="module")
def split_run(ico, tmp_path_factory):
    """Three steps of a four-step run: its folder."""
    workdir = tmp_path_factory.mktemp("split")
    result = train(CONFIG.replace(steps=3), [ico], workdir=workdir, stream=io.StringIO())
    assert result.state.step == 3 and (workdir / "checkpoint.msgpack").is_file()
    return workdir


def test_a_resumed_run_matches_an_uninterrupted_one_and_validates_at_the_end(ico, split_run, tmp_path):
    log = io.StringIO()
    held_back = training_mesh("held", trimesh.creation.icosphere(2))
    whole = train(CONFIG, [ico], validation=[held_back], workdir=tmp_path / "whole", stream=log)
    assert whole.state.step == 4 and [h["step"] for h in whole.history] == [1, 2, 3, 4]
    # Validation at the end only (validation_every=0), in the last row and in the log.
    assert "validation" in whole.history[-1] and all("validation" not in h for h in whole.history[:-1])
    assert f"validation at step 4: {whole.history[-1]['validation']:.2f} deg" in log.getvalue()
    shutil.copytree(split_run, tmp_path / "split")
    log = io.StringIO()
    resumed = train(CONFIG, [ico], workdir=tmp_path / "split", stream=log)
    assert "resuming" in log.getvalue() and resumed.state.step == 4
    assert leaves_equal(whole.params, resumed.params)
    assert [h["loss"] for h in whole.history] == [h["loss"] for h in resumed.history]
    assert read_saved_run(tmp_path / "split" / "checkpoint.msgpack").step == 4
    # A checkpoint refuses a run whose configuration differs in what shapes the result.
    with pytest.raises(ValueError, match=r"different configuration \(learning_rate differ\)"):
        train(CONFIG.replace(learning_rate=1e-3), [ico], workdir=tmp_path / "split", stream=io.StringIO())


def test_init_from_starts_a_new_run_from_a_checkpoint(ico, split_run, tmp_path):
    saved = split_run / "checkpoint.msgpack"
    log = io.StringIO()
    tuned = train(CONFIG.replace(steps=0, init_from=str(saved)), [ico], workdir=tmp_path, stream=log)
    assert "starting from the parameters" in log.getvalue()
    assert leaves_equal(tuned.params, read_saved_run(saved).params)
    assert not leaves_equal(tuned.params, init_state(CONFIG).params)
    wider = CONFIG.replace(network=TINY.replace(head_width=48), init_from=str(saved))
    with pytest.raises(ValueError, match="shape"):
        train(wider, [ico], workdir=tmp_path / "wider", stream=io.StringIO())


def test_a_grafted_run_with_a_new_weights_rate_resumes_exactly_and_moves_its_new_input(ico, split_run, tmp_path):
    # The saved network has six inputs; this one adds the noise channel and speeds its weights up.
    saved = split_run / "checkpoint.msgpack"
    config = CONFIG.replace(steps=2, init_from=str(saved), new_weights_rate=20.0,
                            network=TINY.replace(noise_channel=True, in_features=7))
    whole = train(config, [ico], workdir=tmp_path / "whole", stream=io.StringIO())
    first = train(config.replace(steps=1), [ico], workdir=tmp_path / "split", stream=io.StringIO())
    resumed = train(config, [ico], workdir=tmp_path / "split", stream=io.StringIO())
    assert first.state.step == 1 and leaves_equal(whole.params, resumed.params)
    plain = train(config.replace(new_weights_rate=1.0), [ico], workdir=tmp_path / "plain", stream=io.StringIO())
    moved = lambda result: float(abs(result.params["down0"]["W"][:, 6]).max())  # noqa: E731
    assert moved(whole) > 5 * moved(plain) > 0


def test_a_checkpoint_without_a_newer_nested_option_resumes_with_its_default(ico, split_run, tmp_path):
    from flax import serialization

    shutil.copytree(split_run, tmp_path, dirs_exist_ok=True)
    path = tmp_path / "checkpoint.msgpack"
    payload = serialization.msgpack_restore(path.read_bytes())
    saved = json.loads(payload["config"])
    del saved["network"]["frame"], saved["init_from"]  # as written before these options existed
    payload["config"] = json.dumps(saved)
    path.write_bytes(serialization.msgpack_serialize(payload))
    with pytest.raises(ValueError, match="network"):
        train(CONFIG.replace(network=TINY.replace(frame="principal_axes")), [ico], workdir=tmp_path,
              stream=io.StringIO())
    resumed = train(CONFIG, [ico], workdir=tmp_path, stream=io.StringIO())
    assert resumed.state.step == 4


def test_progress_prints_a_line_every_log_every_steps_off_a_terminal_and_a_bar_on_one():
    stream = io.StringIO()
    progress = Progress(total=5, start=0, log_every=2, stream=stream)
    for step in range(1, 6):
        progress.update(step, 10.0 + step, validation=3.0 if step == 3 else None)
    lines = stream.getvalue().splitlines()
    assert [line.split(" step ")[1].split()[0] for line in lines] == ["2/5", "3/5", "4/5", "5/5"]
    assert "loss  13.00 deg val   3.00 deg" in lines[1] and "val" not in lines[0]

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    terminal = Terminal()
    bar = Progress(total=2, start=0, log_every=100, stream=terminal, unit="e-3 diag", factor=1e3)
    bar.update(1, 0.004)
    bar.update(2, 0.002)
    text = terminal.getvalue()
    assert text.count("\r") == 2 and text.endswith("\n") and "loss   2.00 e-3 diag" in text
    assert "[############............]" in text
