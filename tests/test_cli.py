"""The command line: single files, batches, pipes, refusals before any work, one-line errors,
Ctrl-C, --version, info, and --help without JAX; model files."""

import json
import re
import os
import subprocess
import sys
import textwrap
from io import BytesIO
from pathlib import Path

import jax
import numpy as np
import pytest
import trimesh

import jaxdenoise
from jaxdenoise import cli, io, pipeline, unet, weights

ROOT = Path(__file__).resolve().parent.parent
TINY = unet.UNetConfig(m=4, widths=(8, 16, 16), head_width=32)
FAST = ["--iterations", "2", "--refinement", "none"]


def _untrained(config, seed=0):
    """Parameters of the shapes init_params gives, drawn with numpy: an untrained network
    without compiling JAX's random initialisation (which takes a minute on a busy 2-core CPU)."""
    shapes = jax.eval_shape(lambda key: unet.init_params(key, config), jax.random.key(0))
    rng = np.random.default_rng(seed)
    return jax.tree_util.tree_map(lambda s: (0.1 * rng.standard_normal(s.shape)).astype(s.dtype), shapes)


@pytest.fixture(scope="module")
def model_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("model") / "tiny.msgpack"
    weights.save_model(path, _untrained(TINY), TINY)
    return path


def _noisy_sphere(subdivisions=2, seed=0):
    sphere = trimesh.creation.icosphere(subdivisions)
    noise = 0.01 * np.random.default_rng(seed).normal(size=sphere.vertices.shape)
    return trimesh.Trimesh(sphere.vertices + noise, sphere.faces, process=False)


def _run(argv, capsys):
    rc = cli.main([str(a) for a in argv])
    captured = capsys.readouterr()
    return rc, captured.out, captured.err.strip().splitlines()


def _env():
    return dict(os.environ, PYTHONPATH=str(ROOT), JAXDENOISE_CACHE="off")


def test_model_file_round_trips_parameters_and_configuration(tmp_path):
    params = _untrained(TINY, seed=1)
    params2, config2 = weights.load_model(weights.save_model(tmp_path / "m.msgpack", params, TINY))
    assert config2 == TINY
    flat, flat2 = jax.tree_util.tree_leaves(params), jax.tree_util.tree_leaves(params2)
    assert len(flat) == len(flat2)
    for a, b in zip(flat, flat2):
        np.testing.assert_array_equal(np.asarray(a), b)


def test_a_file_that_is_not_a_model_is_refused(tmp_path):
    (tmp_path / "junk.msgpack").write_bytes(b"not msgpack at all")
    with pytest.raises(weights.WeightsError, match="not a jaxdenoise model"):
        weights.load_model(tmp_path / "junk.msgpack")
    with pytest.raises(weights.WeightsError, match="no weights file"):
        weights.load_model(tmp_path / "absent.msgpack")


@pytest.mark.skipif(weights.bundled_bytes() is None, reason="this build bundles no weights")
def test_denoise_a_file_with_the_bundled_model(tmp_path, capsys):
    noisy = _noisy_sphere()
    io.save_mesh(noisy, tmp_path / "in.off")
    rc, _, err = _run(["denoise", tmp_path / "in.off", tmp_path / "out.ply", "--iterations", "5"], capsys)
    assert rc == 0 and len(err) == 1 and "320 faces" in err[0]
    out = io.load_mesh(tmp_path / "out.ply")
    np.testing.assert_array_equal(out.faces, noisy.faces)
    assert out.vertices.shape == noisy.vertices.shape and not np.allclose(out.vertices, noisy.vertices)


@pytest.mark.skipif(weights.bundled_bytes("scan") is None, reason="this build bundles no scan model")
def test_denoise_an_open_scan_with_the_bundled_scan_model_along_the_camera_rays(tmp_path, capsys):
    sphere = _noisy_sphere()
    keep = np.asarray(sphere.triangles_center)[:, 2] < 0.3  # a cap cut off: an open mesh, with a border
    scan = trimesh.Trimesh(sphere.vertices, np.asarray(sphere.faces)[keep], process=False)
    io.save_mesh(scan, tmp_path / "scan.ply")
    rc, _, err = _run(["denoise", tmp_path / "scan.ply", tmp_path / "out.ply", "--model", "scan", "--camera", "0,0,-4",
                       "--iterations", "5", "-v"], capsys)
    assert rc == 0 and weights.sha256(model="scan") in "\n".join(err)
    given, out = io.load_mesh(tmp_path / "scan.ply"), io.load_mesh(tmp_path / "out.ply")
    moved, rays = out.vertices - given.vertices, given.vertices - [0.0, 0.0, -4.0]
    assert np.abs(moved).max() > 0 and np.abs(np.cross(moved, rays / np.linalg.norm(rays, axis=1, keepdims=True))).max() < 1e-5


def test_the_file_written_is_what_denoise_returns(tmp_path, model_file, capsys):
    # Duplicated faces, unreferenced vertices and a quad: on main at 2f36d52 the command line
    # dropped the first two (1380 -> 1280 faces, 742 -> 642 vertices) and the API kept them.
    sphere = _noisy_sphere(3)
    v = np.asarray(sphere.vertices)
    lines = ["v 9 9 9"] + [f"v {x!r} {y!r} {z!r}" for x, y, z in v.tolist()] + ["v 7 7 7"]
    faces = np.asarray(sphere.faces) + 2
    lines += [f"f {a} {b} {c}" for a, b, c in faces.tolist()]
    lines += [f"f {a} {b} {c}" for a, b, c in faces[:100].tolist()]  # duplicated faces
    a, b, c = faces[0]
    lines.append(f"f {a} {b} {c} {faces[1][2]}")  # a quad
    (tmp_path / "in.obj").write_text("\n".join(lines) + "\n")
    rc, _, _ = _run(["denoise", tmp_path / "in.obj", tmp_path / "out.ply", "--weights", model_file, *FAST], capsys)
    assert rc == 0
    written = io.load_mesh(tmp_path / "out.ply")
    params, config = weights.load_model(model_file)
    options = pipeline.DenoiseOptions(iterations=2, refinement="none")
    expected = pipeline.denoise(io.load_mesh(tmp_path / "in.obj"), params, config, options)
    assert len(written.faces) == 1280 + 100 + 2 and len(written.vertices) == 642 + 2
    np.testing.assert_array_equal(written.faces, expected.faces)
    np.testing.assert_array_equal(written.vertices, expected.vertices)


def test_a_view_direction_or_camera_reaches_denoise(tmp_path, model_file, capsys, monkeypatch):
    io.save_mesh(_noisy_sphere(), tmp_path / "in.obj")
    seen = []
    real = pipeline.denoise
    monkeypatch.setattr(pipeline, "denoise",
                        lambda m, p, c, options, **kw: seen.append(options) or real(m, p, c, options, **kw))
    # A first coordinate below zero works with '=' or as the next word (which argparse alone refuses).
    for flag, text, field in (("--view-direction", "=-1,0,2.5", "view_direction"),
                              ("--view-direction", " -1,0,2.5", "view_direction"), ("--camera", " 0,0,-3", "camera")):
        argv = ["denoise", tmp_path / "in.obj", tmp_path / "out.ply", "--weights", model_file, *FAST]
        argv += [flag + text] if text.startswith("=") else [flag, text.strip()]
        rc, _, err = _run(argv, capsys)
        assert rc == 0, err
        assert getattr(seen[-1], field) == ((-1.0, 0.0, 2.5) if field == "view_direction" else (0.0, 0.0, -3.0))
    moved = io.load_mesh(tmp_path / "out.ply").vertices - io.load_mesh(tmp_path / "in.obj").vertices
    rays = io.load_mesh(tmp_path / "in.obj").vertices - [0.0, 0.0, -3.0]
    assert np.abs(np.cross(moved, rays / np.linalg.norm(rays, axis=1, keepdims=True))).max() < 1e-5


def test_a_survey_offset_survives_the_command_line(tmp_path, model_file, capsys):
    sphere = _noisy_sphere()
    far = trimesh.Trimesh(sphere.vertices + [5e6, 5e6, 0], sphere.faces, process=False)
    io.save_mesh(far, tmp_path / "far.obj")
    rc, _, _ = _run(["denoise", tmp_path / "far.obj", tmp_path / "out.ply", "--weights", model_file, *FAST], capsys)
    assert rc == 0
    y = io.load_mesh(tmp_path / "out.ply").vertices[:, 1]
    assert len(np.unique(y)) > 100  # float32 left 5 distinct values on main at 2f36d52


@pytest.mark.parametrize(
    "make_input, message",
    [
        (lambda d: d / "missing.obj", "missing.obj"),
        (lambda d: (d / "broken.obj").write_text("v 0 0 0\nf 1 2 3\n") and d / "broken.obj", "broken.obj"),
        (lambda d: (d / "empty.ply").write_bytes(b"") or d / "empty.ply", "empty.ply"),
        (lambda d: (d / "text.ply").write_text("hello\n") and d / "text.ply", "not a PLY file"),
        (lambda d: (d / "garbage.off").write_text("1 2\n3\n") and d / "garbage.off", "not an OFF file"),
    ],
)
def test_bad_files_fail_with_one_line_and_status_2(tmp_path, model_file, capsys, make_input, message):
    path = make_input(tmp_path)
    rc, _, err = _run(["denoise", path, tmp_path / "out.ply", "--weights", model_file], capsys)
    assert rc == 2 and len(err) == 1
    assert err[0].startswith("jaxdenoise denoise: error:") and message in err[0]
    assert not (tmp_path / "out.ply").exists()


@pytest.fixture
def no_model(monkeypatch):
    """Fails the test if the model is loaded: refusals must come before any work."""
    def refuse(*_):
        raise AssertionError("the model was loaded before the refusal")

    monkeypatch.setattr(weights, "load", refuse)


@pytest.mark.parametrize(
    "output, problem",
    [
        ("out.dae", "'.dae'"), ("out.3mf", "'.3mf'"), ("out.xyz", "'.xyz'"), ("out.foo", "'.foo'"),
        ("out", "no extension"), ("folder", "is a folder"), ("-", "needs --format"),
        ("missing/out.ply", "does not exist"), ("in.obj", "is the input file"),
    ],
)
def test_bad_outputs_are_refused_before_any_work(tmp_path, capsys, no_model, output, problem):
    # On main at 2f36d52: tracebacks, raw tuples, 0-byte files, the input silently overwritten,
    # a missing folder found only after the whole denoise.
    io.save_mesh(_noisy_sphere(), tmp_path / "in.obj")
    (tmp_path / "folder").mkdir()
    before = sorted(os.listdir(tmp_path))
    original = (tmp_path / "in.obj").read_bytes()
    rc, out, err = _run(["denoise", tmp_path / "in.obj", output if output == "-" else tmp_path / output], capsys)
    assert rc == 2 and len(err) == 1 and err[0].startswith("jaxdenoise denoise: error:") and problem in err[0]
    assert out == "" and sorted(os.listdir(tmp_path)) == before
    assert (tmp_path / "in.obj").read_bytes() == original


def test_the_input_is_overwritten_only_with_force(tmp_path, model_file, capsys):
    io.save_mesh(_noisy_sphere(), tmp_path / "in.obj")
    original = (tmp_path / "in.obj").read_bytes()
    rc, _, _ = _run(["denoise", tmp_path / "in.obj", tmp_path / "in.obj", "--weights", model_file, *FAST, "--force"], capsys)
    assert rc == 0 and (tmp_path / "in.obj").read_bytes() != original
    assert sorted(os.listdir(tmp_path)) == ["in.obj"]


def test_unwritable_output_folder_is_refused_before_any_work(tmp_path, capsys, no_model, monkeypatch):
    io.save_mesh(_noisy_sphere(), tmp_path / "in.obj")
    locked = tmp_path / "locked"
    locked.mkdir()
    real = os.access
    monkeypatch.setattr(os, "access", lambda p, mode: False if os.fspath(p) == str(locked) else real(p, mode))
    rc, _, err = _run(["denoise", tmp_path / "in.obj", locked / "out.ply"], capsys)
    assert rc == 2 and len(err) == 1 and "not writable" in err[0]


@pytest.mark.parametrize(
    "argv, problem",
    [
        (["demo", "--faces", "0"], "--faces: must be an integer from 500"),
        (["demo", "--seed", "-1"], "--seed: must be an integer at least 0"),
        (["denoise", "a.obj", "b.obj", "--iterations", "-3"], "--iterations: must be an integer from 0 to 10,000"),
        (["denoise", "a.obj", "b.obj", "--patch-faces", "100"], "--patch-faces: must be an integer at least 2,000"),
        (["denoise", "a.obj", "b.obj", "--refinement", "strong"], "--refinement: invalid choice"),
        (["denoise", "a.obj", "b.obj", "--format", "dae"], "unsupported mesh format"),
        (["denoise", "a.obj", "b.obj", "--view-direction", "0,0,0"], "--view-direction: view direction must not be all zero"),
        (["denoise", "a.obj", "b.obj", "--view-direction", "1,nan,0"], "must be three finite numbers, got (1.0, nan, 0.0)"),
        (["denoise", "a.obj", "b.obj", "--camera", "1,2"], "--camera: camera must be three numbers X,Y,Z, got '1,2'"),
        (["denoise", "a.obj", "b.obj", "--camera", "0,0,1", "--view-direction", "0,0,1"], "not allowed with argument"),
    ],
)
def test_bad_options_are_refused_in_one_line_with_the_range(argv, problem, capsys):
    # On main at 2f36d52 `demo --faces 0` gave two numpy warnings and "arange: cannot compute length".
    with pytest.raises(SystemExit) as exit_:
        cli.main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert exit_.value.code == 2 and len(err) == 1 and problem in err[0]
    assert err[0].startswith(f"jaxdenoise {argv[0]}: error:")


def test_refusals_of_paths_are_one_line(tmp_path, capsys, no_model):
    for argv, problem in (
        (["denoise", tmp_path / "a.obj"], "no output given"),
        (["denoise", "a", "b", "c"], "-o OUTDIR"),
        (["denoise", "-", tmp_path / "out.obj"], "needs --format"),
        (["denoise", tmp_path / "nothing.obj", tmp_path / "out.obj"], "no mesh file at"),
        (["denoise", tmp_path, tmp_path / "out"], "no mesh files"),
        (["denoise", tmp_path, "-"], "standard output"),
        (["denoise", "--weights", tmp_path / "absent.msgpack", "-", "-", "--format", "obj"], "no weights file"),
    ):
        rc, _, err = _run(argv, capsys)
        assert rc == 2 and len(err) == 1 and problem in err[0], (argv, err)


def test_ctrl_c_ends_with_130_one_line_and_no_file(tmp_path, model_file, capsys, monkeypatch):
    io.save_mesh(_noisy_sphere(), tmp_path / "in.obj")

    def interrupted(*_, **__):
        raise KeyboardInterrupt

    monkeypatch.setattr(pipeline, "denoise", interrupted)
    rc, out, err = _run(["denoise", tmp_path / "in.obj", tmp_path / "out.ply", "--weights", model_file], capsys)
    assert rc == 130 and err == ["jaxdenoise denoise: interrupted"] and out == ""
    assert sorted(os.listdir(tmp_path)) == ["in.obj"]


def _folder_with_one_broken_file(root: Path) -> Path:
    inputs = root / "in"
    (inputs / "sub").mkdir(parents=True)
    io.save_mesh(_noisy_sphere(1, 0), inputs / "a.obj")
    io.save_mesh(_noisy_sphere(1, 1), inputs / "b.ply")
    io.save_mesh(_noisy_sphere(1, 2), inputs / "sub" / "c.off")
    (inputs / "broken.obj").write_text("v 0 0 0\nf 1 2 3\n")
    (inputs / "notes.txt").write_text("not a mesh\n")
    return inputs


def test_batch_over_a_folder_reports_and_skips_a_broken_file(tmp_path, model_file, capsys):
    inputs = _folder_with_one_broken_file(tmp_path)
    out = tmp_path / "out"
    rc, _, err = _run(["denoise", inputs, out, "--recursive", "--weights", model_file, *FAST], capsys)
    assert rc == 1
    assert sorted(p.relative_to(out).as_posix() for p in out.rglob("*.*")) == ["a.obj", "b.ply", "sub/c.off"]
    broken = [line for line in err if "broken.obj" in line]
    assert len(broken) == 1 and "failed" in broken[0] and "missing vertices" in broken[0]
    assert err[-1].startswith("3 done, 0 skipped, 1 failed in")
    for name in ("a.obj", "b.ply", "sub/c.off"):
        assert io.load_mesh(out / name).faces.shape == (80, 3)

    # --skip-existing resumes: only the missing output is made again.
    (out / "b.ply").unlink()
    stamp = (out / "a.obj").stat().st_mtime_ns
    rc, _, err = _run(["denoise", inputs, out, "--recursive", "--skip-existing", "--weights", model_file, *FAST], capsys)
    assert rc == 1 and err[-1].startswith("1 done, 2 skipped, 1 failed")
    assert (out / "b.ply").is_file() and (out / "a.obj").stat().st_mtime_ns == stamp


def test_batch_of_files_into_a_folder_in_one_format(tmp_path, model_file, capsys):
    inputs = _folder_with_one_broken_file(tmp_path)
    out = tmp_path / "made" / "here"
    rc, _, err = _run(["denoise", inputs / "a.obj", inputs / "sub" / "c.off", "-o", out, "--format", "ply",
                       "--weights", model_file, *FAST], capsys)
    assert rc == 0 and err[-1].startswith("2 done, 0 skipped, 0 failed")
    assert sorted(os.listdir(out)) == ["a.ply", "c.ply"]
    # Without --recursive a folder gives its own files only.
    rc, _, err = _run(["denoise", inputs, "-o", tmp_path / "flat", "--weights", model_file, *FAST], capsys)
    assert rc == 1 and sorted(os.listdir(tmp_path / "flat")) == ["a.obj", "b.ply"]


def test_batch_refuses_name_collisions_and_writing_over_its_inputs(tmp_path, capsys, no_model):
    inputs = _folder_with_one_broken_file(tmp_path)
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "a.ply").write_bytes((inputs / "b.ply").read_bytes())
    rc, _, err = _run(["denoise", inputs / "a.obj", tmp_path / "other" / "a.ply", "-o", tmp_path / "o", "--format", "obj"], capsys)
    assert rc == 2 and "would both be written" in err[0]
    rc, _, err = _run(["denoise", inputs, inputs], capsys)
    assert rc == 2 and "would overwrite its input" in err[0]


def test_pipes_round_trip_byte_for_byte(tmp_path, model_file, capsys):
    io.save_mesh(_noisy_sphere(), tmp_path / "in.obj")
    args = ["--weights", str(model_file), *FAST]
    rc, _, _ = _run(["denoise", tmp_path / "in.obj", tmp_path / "file.obj", *args], capsys)
    assert rc == 0
    piped = subprocess.run(
        [sys.executable, "-m", "jaxdenoise", "denoise", "-", "-", "--format", "obj", *args],
        input=(tmp_path / "in.obj").read_bytes(), capture_output=True, env=_env(), cwd=tmp_path, check=True)
    assert piped.stdout == (tmp_path / "file.obj").read_bytes()  # nothing but the mesh on stdout
    assert len(piped.stderr.decode().strip().splitlines()) == 1
    # What was written reads back and writes out again to the same bytes, in every lossless format.
    for ext in ("obj", "off", "ply"):
        data = io.mesh_bytes(io.load_mesh_bytes(piped.stdout, "obj"), ext)
        assert io.mesh_bytes(io.load_mesh_bytes(data, ext), ext) == data


def test_standard_input_to_a_file_and_a_file_to_standard_output(tmp_path, model_file, capfd, monkeypatch):
    io.save_mesh(_noisy_sphere(), tmp_path / "in.ply")
    args = ["--weights", model_file, *FAST]
    assert cli.main([str(a) for a in ["denoise", tmp_path / "in.ply", tmp_path / "file.ply", *args]]) == 0
    monkeypatch.setattr(sys, "stdin", type("Stdin", (), {"buffer": BytesIO((tmp_path / "in.ply").read_bytes())})())
    assert cli.main([str(a) for a in ["denoise", "-", tmp_path / "from_stdin.ply", "--format", "ply", *args]]) == 0
    assert (tmp_path / "from_stdin.ply").read_bytes() == (tmp_path / "file.ply").read_bytes()
    capfd.readouterr()
    assert cli.main([str(a) for a in ["denoise", tmp_path / "in.ply", "-", "--format", "ply", *args]]) == 0
    assert capfd.readouterr().out.startswith("ply\nformat binary_little_endian")


def test_verbose_says_what_runs(tmp_path, model_file, capsys):
    io.save_mesh(_noisy_sphere(), tmp_path / "in.obj")
    rc, _, err = _run(["denoise", tmp_path / "in.obj", tmp_path / "out.obj", "-v", "--weights", model_file, *FAST], capsys)
    text = "\n".join(err)
    assert rc == 0
    assert f"backend {jax.default_backend()}" in text and weights.sha256(model_file) in text
    assert "320 faces" in text and "1 patch" in text and "denoise" in text and "write" in text
    # The time of each stage the run went through, in the order they ran.
    stages = re.search(r"denoise [0-9.]+ s \((.*)\), write", text).group(1)
    assert [part.rsplit(" ", 2)[0] for part in stages.split(", ")][:3] == ["prepare", "network", "vertex update"]


def test_info_prints_versions_devices_model_and_cache(capsys):
    rc, out, _ = _run(["info"], capsys)
    assert rc == 0
    assert f"jaxdenoise {jaxdenoise.__version__}" in out and f"jax {jax.__version__}" in out
    assert "numpy" in out and "trimesh" in out and "devices:" in out and "compilation cache:" in out
    if weights.bundled_bytes() is not None:
        assert weights.sha256() in out
        from jaxdenoise import routing

        for route in routing.ROUTES:  # each route: its files and its refinement's threshold
            line = next(line for line in out.splitlines() if line.strip().startswith(f"route {route.name}:"))
            assert all(name in line for name in route.files) and f"{route.adaptive['threshold']:.3f}" in line


def test_help_version_and_refusals_import_no_jax(tmp_path):
    (tmp_path / "in.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    cases = [["--help"], ["--version"], ["denoise", "--help"], ["demo", "--help"], ["info", "--help"],
             ["demo", "--faces", "0"], ["denoise", "in.obj", "out.dae"], ["denoise", "in.obj", "in.obj"],
             ["denoise", "in.obj", "missing/out.ply"], ["denoise", "-", "-"], ["denoise", "in.obj", "o.obj", "--iterations", "-1"],
             ["denoise", "in.obj", "o.obj", "--camera", "1,x,2"]]
    script = textwrap.dedent(f"""
        import contextlib, io, json, sys
        from jaxdenoise import cli
        found = []
        for argv in {cases!r}:
            with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
                try:
                    cli.main(argv)
                except SystemExit:
                    pass
            found.append([m for m in ("jax", "jaxlib", "trimesh", "numpy", "rich") if m in sys.modules])
        print(json.dumps(found))
    """)
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=_env(), cwd=tmp_path, check=True)
    imported = json.loads(result.stdout)
    assert imported == [[] for _ in cases], list(zip(cases, imported))


def test_version_and_help_as_a_module():
    version = subprocess.run([sys.executable, "-m", "jaxdenoise", "--version"], capture_output=True, text=True,
                             env=_env(), check=True)
    assert version.stdout.strip() == f"jaxdenoise {jaxdenoise.__version__}"
    helped = subprocess.run([sys.executable, "-m", "jaxdenoise", "denoise", "--help"], capture_output=True, text=True,
                            env=_env(), check=True)
    assert "-o OUTDIR" in helped.stdout and "triangles" in helped.stdout and "--skip-existing" in helped.stdout


def test_demo_writes_meshes_and_a_picture(tmp_path, model_file, capsys):
    rc = cli.main(["demo", "--out", str(tmp_path), "--faces", "2000", "--weights", str(model_file), "--iterations", "5"])
    assert rc == 0
    for name in ("clean.ply", "noisy.ply", "denoised.ply", "noisy-denoised-clean.png"):
        assert (tmp_path / name).is_file()
    assert "mean angular error of face normals: noisy" in capsys.readouterr().out


def test_the_demo_s_default_is_denoise_s_routed_default(tmp_path, capsys):
    from jaxdenoise import io, noise, pipeline, procedural

    assert cli.main(["demo", "--out", str(tmp_path), "--faces", "2000", "--iterations", "5"]) == 0
    _, clean = procedural.procedural_mesh("cad", n_faces=2000, seed=0)
    expected = pipeline.denoise(noise.add_noise(clean, "n2", seed=0), options=pipeline.DenoiseOptions(iterations=5))
    written = io.load_mesh(tmp_path / "denoised.ply")
    np.testing.assert_allclose(written.vertices, expected.vertices, atol=1e-5)


def test_a_bundled_model_is_chosen_by_name_and_never_with_a_weights_file(tmp_path, model_file, capsys):
    for argv, message in ((["--model", "scan", "--weights", model_file], "not allowed with argument --model"),
                          (["--model", "nope"], "invalid choice: 'nope'")):
        with pytest.raises(SystemExit) as exit_:
            cli.main([str(a) for a in ["denoise", "a.obj", "b.obj", *argv]])
        assert exit_.value.code == 2 and message in capsys.readouterr().err
