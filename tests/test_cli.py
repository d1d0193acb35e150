"""The command line (``jaxdenoise.cli``, also ``python -m jaxdenoise``): round trips, options,
clean failures."""

import subprocess
import sys

import jax
import numpy as np
import pytest
import trimesh

from jaxdenoise import cli, pipeline, unet, weights
from tests.helpers import TINY


@pytest.fixture(scope="module")
def model_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("model") / "model.msgpack"
    weights.save_model(path, unet.init_params(jax.random.key(0), TINY), TINY)
    return path


def test_denoise_round_trips_a_file(tmp_path, model_file, capsys):
    sphere = trimesh.creation.icosphere(3)
    noisy = trimesh.Trimesh(sphere.vertices + 0.01 * np.random.default_rng(0).normal(size=sphere.vertices.shape), sphere.faces)
    noisy.export(tmp_path / "in.off")
    rc = cli.main(["denoise", str(tmp_path / "in.off"), str(tmp_path / "out.ply"), "--weights", str(model_file),
                   "--iterations", "5", "--frame-averaging", "signs"])
    assert rc == 0
    out = trimesh.load(tmp_path / "out.ply", process=False)
    np.testing.assert_array_equal(out.faces, noisy.faces)
    assert out.vertices.shape == noisy.vertices.shape and not np.allclose(out.vertices, noisy.vertices)
    err = capsys.readouterr().err
    assert f"denoising {tmp_path / 'in.off'} (1280 faces)" in err and f"wrote {tmp_path / 'out.ply'} in" in err


@pytest.mark.parametrize(
    "make_input, message",
    [
        (lambda d: d / "missing.obj", "missing.obj"),
        (lambda d: (d / "broken.obj").write_text("v 0 0 0\nf 1 2 3\n") and d / "broken.obj", "broken.obj"),
        (lambda d: (d / "empty.ply").write_bytes(b"") or d / "empty.ply", "empty.ply"),
    ],
)
def test_bad_files_fail_with_one_line_and_status_2(tmp_path, model_file, capsys, make_input, message):
    path = make_input(tmp_path)
    rc = cli.main(["denoise", str(path), str(tmp_path / "out.ply"), "--weights", str(model_file)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert err[-1].startswith("jaxdenoise denoise: error:") and "Traceback" not in "\n".join(err)
    assert message in err[-1]


def test_a_file_that_is_not_a_model_fails_with_status_2(tmp_path, capsys):
    (tmp_path / "junk.msgpack").write_bytes(b"not msgpack at all")
    trimesh.creation.icosphere(1).export(tmp_path / "in.obj")
    assert cli.main(["denoise", str(tmp_path / "in.obj"), str(tmp_path / "out.obj"), "--weights",
                     str(tmp_path / "junk.msgpack")]) == 2
    assert "junk.msgpack is not a jaxdenoise model file" in capsys.readouterr().err


def test_without_weights_the_command_says_none_are_bundled(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(weights, "bundled_bytes", lambda: None)
    trimesh.creation.icosphere(1).export(tmp_path / "in.obj")
    assert cli.main(["denoise", str(tmp_path / "in.obj"), str(tmp_path / "out.obj")]) == 2
    assert "no trained weights are bundled" in capsys.readouterr().err
    assert not (tmp_path / "out.obj").exists()


def test_help_runs_as_a_module():
    out = subprocess.run([sys.executable, "-m", "jaxdenoise", "--help"], capture_output=True, text=True, check=True)
    assert "denoise" in out.stdout and "demo" in out.stdout


def test_no_command_prints_the_help(capsys):
    assert cli.main([]) == 0
    assert "usage: jaxdenoise" in capsys.readouterr().out


def test_the_demo_command_runs_the_demo_with_the_options_and_model_it_was_given(tmp_path, model_file, monkeypatch):
    from jaxdenoise import demo

    calls = []
    monkeypatch.setattr(demo, "run", lambda *args: calls.append(args) or 0)
    assert cli.main(["demo", "--out", str(tmp_path), "--faces", "2000", "--seed", "3", "--weights", str(model_file),
                     "--iterations", "5", "--refinement", "none"]) == 0
    ((out, faces, seed, options, params, config),) = calls
    assert (out, faces, seed) == (tmp_path, 2000, 3)
    assert options == pipeline.DenoiseOptions(iterations=5, refinement="none")
    assert config == TINY and unet.n_params(config) == sum(np.size(a) for a in jax.tree_util.tree_leaves(params))


def test_the_command_line_uses_the_library_defaults_unless_told():
    args = cli._parser().parse_args(["denoise", "in.obj", "out.obj"])
    assert cli._options(args) == pipeline.DenoiseOptions()
    args = cli._parser().parse_args(["denoise", "in.obj", "out.obj", "--iterations", "60", "--frame-averaging",
                                     "signs", "--patch-faces", "5000"])
    assert cli._options(args) == pipeline.DenoiseOptions(iterations=60, frame_averaging="signs", patch_faces=5000)
    for choice in ("none", "bilateral", "adaptive"):
        args = cli._parser().parse_args(["denoise", "in.obj", "out.obj", "--refinement", choice])
        assert cli._options(args) == pipeline.DenoiseOptions(refinement=choice)


@pytest.mark.parametrize("flags, message", [
    (["--iterations", "-1"], "--iterations must be >= 0, got -1"),
    (["--patch-faces", "50"], "--patch-faces must be at least 100, got 50"),
])
def test_bad_numbers_are_refused_with_status_2(tmp_path, capsys, flags, message):
    assert cli.main(["denoise", str(tmp_path / "in.obj"), str(tmp_path / "out.obj")] + flags) == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize("flags, message", [
    (["--frame-averaging", "random"], "invalid choice: 'random'"),  # retired
    (["--frame-averaging", "all"], "invalid choice: 'all'"),
    (["--rotations", "3"], "unrecognized arguments: --rotations 3"),  # retired
    (["--refinement", "median"], "invalid choice: 'median'"),
])
def test_unknown_choices_and_retired_options_are_refused_by_argparse(capsys, flags, message):
    with pytest.raises(SystemExit):
        cli.main(["denoise", "in.obj", "out.obj"] + flags)
    assert message in capsys.readouterr().err
