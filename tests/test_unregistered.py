"""Unregistered training (paper 6.4-6.5): the examples' extra arrays, a Chamfer step that learns,
and ``experiments.unregistered`` end to end on the tiny configuration."""

import io
import json
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from experiments import evaluation, synthetic, unregistered
from experiments.configs import get_config
from jaxdenoise import mesh, pipeline
from jaxdenoise.training import checkpoint, examples, loop
from jaxdenoise.training import losses as training_losses

CONFIG = get_config("test")
VARIANTS = unregistered.variant_configs(CONFIG.train)


@pytest.fixture(scope="module")
def training_meshes():
    # The on-disk cache of compiled programs that the experiments use, enabled before the first
    # compile here so that a second run of this file skips most compiling.
    pipeline.enable_compilation_cache()
    return synthetic.load_data(CONFIG)[0]


@pytest.fixture(scope="module")
def example(training_meshes):
    return examples.ExampleSource(training_meshes, VARIANTS["chamfer"].replace(chamfer_target="surface")).build(0)


def test_example_holds_the_noisy_mesh_in_network_order_and_unshared_clean_points(example, training_meshes):
    data = example.unregistered
    n_pad, n = example.features.shape[0], example.n_faces
    assert data.faces.shape == (n_pad, 3) and data.face_mask.sum() == n and not data.face_mask[n:].any()
    assert (data.faces[n:] == data.vertices.shape[0] - 1).all() and not data.vertices[-1].any()
    # Row k of the faces is the face whose noisy normal is row k of the features.
    normals = mesh.face_normals_and_areas(data.vertices.astype(np.float64), data.faces[:n])[0]
    real = np.linalg.norm(normals, axis=1) > 0
    np.testing.assert_allclose(normals[real], example.features[:n][real, :3], atol=1e-4)
    # The ground truth is a fixed number of points on the clean surface, none of them a vertex.
    assert data.target_points.shape == (VARIANTS["chamfer"].chamfer_points, 3) and data.target_mask.all()
    used = data.vertices[np.unique(data.faces[:n])]
    gaps = np.linalg.norm(data.target_points[:, None] - used[None], axis=-1).min(axis=1)
    assert gaps.min() > 0
    # ...and near the noisy patch (same frame): within a few noise amplitudes of its vertices.
    assert np.median(gaps) < 0.05
    # Angle-loss examples carry none of this.
    assert examples.ExampleSource(training_meshes, CONFIG.train).build(0).unregistered is None


def test_vertex_targets_are_the_clean_vertices_of_the_example_padded_and_masked(example, training_meshes):
    config = VARIANTS["chamfer"]
    assert config.chamfer_target == "vertices"
    data = examples.ExampleSource(training_meshes, config).build(0).unregistered
    n = int(data.target_mask.sum())
    noisy_used = data.vertices[np.unique(data.faces[data.face_mask])]
    # One clean vertex per noisy vertex of the example, in the same frame (within the noise)...
    assert n == len(noisy_used) and data.target_points.shape[0] >= n and not data.target_mask[n:].any()
    gaps = np.linalg.norm(data.target_points[:n][:, None] - noisy_used[None], axis=-1).min(axis=1)
    assert np.median(gaps) < 0.02
    # ...so a perfect result scores far below the noisy input, unlike surface points.
    from jaxdenoise import chamfer

    mask = np.zeros(len(data.vertices), bool)
    mask[np.unique(data.faces[data.face_mask])] = True
    noisy = float(chamfer.chamfer_loss(jnp.asarray(data.vertices), jnp.asarray(mask), jnp.asarray(data.target_points),
                                       jnp.asarray(data.target_mask), key=None, n_samples=None))
    assert noisy > 0 and float(chamfer.chamfer_loss(jnp.asarray(data.target_points), jnp.asarray(data.target_mask),
                                                    jnp.asarray(data.target_points), jnp.asarray(data.target_mask),
                                                    key=None, n_samples=None)) < 1e-3 * noisy


@pytest.mark.parametrize("label", ["chamfer", "chamfer + multi-scale", "chamfer, implicit solve"])
def test_chamfer_step_lowers_the_loss_on_a_tiny_mesh(label, training_meshes):
    if label == "chamfer, implicit solve":
        config = unregistered.variant_configs(CONFIG.train, vertex_solver="implicit")["chamfer"]
        assert config.vertex_solver == "implicit"
    else:
        config = VARIANTS[label]
    example = examples.ExampleSource(training_meshes, config).build(0)
    state = checkpoint.init_state(config)
    step = training_losses.train_step_for(config)
    features, hierarchy, _, data, seed = training_losses.step_arguments(example, config, np.random.default_rng(0))
    # No rotation and the same queries every step: a fixed objective.
    args = (features, hierarchy, jnp.eye(3), data, seed)
    params, opt_state, losses = state.params, state.opt_state, []
    for _ in range(30):
        params, opt_state, loss = step(params, opt_state, *args)
        losses.append(float(loss))
    assert np.isfinite(losses).all()
    assert losses[-1] < 0.95 * losses[0], losses
    # Validation's loss (every vertex and point, no sampling) agrees in size and also went down.
    before = training_losses.example_chamfer(state.params, example, config)
    after = training_losses.example_chamfer(params, example, config)
    assert after < before and 0.5 < before / losses[0] < 2.0


def test_experiment_runs_end_to_end_on_the_test_config(tmp_path):
    # No held-back mesh: fewer programs to compile (validation is checked above).
    config = CONFIG.replace(validation_meshes=0).replace_train(steps=2)
    out = unregistered.train_and_evaluate(config, tmp_path)
    report = json.loads(out["paths"]["json"].read_text())
    methods = {r["method"] for r in report["rows"]}
    assert methods == {"noisy", "standard", "chamfer", "chamfer + multi-scale"}
    for r in report["rows"]:
        assert r["vertex_distance"] >= 0 and np.isfinite(r["angular_error"])
    noisy = next(r for r in report["rows"] if r["method"] == "noisy")
    assert 0 < noisy["vertex_distance"] < 0.05 and noisy["angular_error"] > 0
    assert set(report["summary"]) == {"vertex_distance", "angular_error"}
    assert set(report["summary"]["angular_error"]["by_level"]) == {"n2"}
    assert {run["loss"] for run in report["runs"].values()} == {"angle", "chamfer", "chamfer_multiscale"}
    for folder in ("standard", "chamfer", "chamfer_multiscale"):
        assert (tmp_path / folder / "checkpoint.msgpack").is_file() and (tmp_path / folder / "model.msgpack").is_file()
    markdown = out["paths"]["markdown"].read_text()
    assert "Vertex distance" in markdown and "angular error" in markdown
    assert out["paths"]["plot"].read_text().startswith("<svg") and out["paths"]["plot"].read_text().count("<svg") == 3


def test_chamfer_training_resumes_exactly(training_meshes, tmp_path):
    config = VARIANTS["chamfer"].replace(steps=4)
    quiet = dict(stream=io.StringIO())
    whole = loop.train(config, training_meshes[:1], workdir=tmp_path / "whole", **quiet)
    loop.train(config.replace(steps=2), training_meshes[:1], workdir=tmp_path / "split", **quiet)
    log = io.StringIO()
    resumed = loop.train(config, training_meshes[:1], workdir=tmp_path / "split", stream=log)
    assert "resuming" in log.getvalue() and "e-3 diag" in log.getvalue() and resumed.state.step == 4
    for a, b in zip(jax.tree_util.tree_leaves(whole.params), jax.tree_util.tree_leaves(resumed.params)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert [h["loss"] for h in whole.history] == [h["loss"] for h in resumed.history]


def test_chamfer_start_takes_a_saved_file_and_refuses_a_missing_one(tmp_path, capsys):
    saved = tmp_path / "standard.msgpack"
    saved.write_bytes(b"")
    options = unregistered.parse_args(["--config", "test", "--chamfer-start", str(saved)])[2]
    assert unregistered.chamfer_start_file(options["chamfer_start"], tmp_path / "work") == str(saved)
    assert unregistered.chamfer_start_file("standard", tmp_path) == str(tmp_path / "standard" / "checkpoint.msgpack")
    assert unregistered.chamfer_start_file("scratch", tmp_path) is None
    with pytest.raises(SystemExit):
        unregistered.parse_args(["--chamfer-start", str(tmp_path / "missing.msgpack")])
    error = capsys.readouterr().err
    assert "missing.msgpack" in error and "neither" in error


def test_multiscale_iterations_option_sets_the_schedule_and_refuses_bad_ones(capsys):
    config = unregistered.parse_args(["--config", "test", "--multiscale-iterations", "2-2-60"])[0]
    assert tuple(config.train.multiscale_iterations) == (2, 2, 60)
    assert tuple(unregistered.parse_args(["--config", "test"])[0].train.multiscale_iterations) == \
        tuple(CONFIG.train.multiscale_iterations)
    for bad in ("2-2", "2-2-0", "80-20-20,5-5-15"):
        with pytest.raises(SystemExit):
            unregistered.parse_args(["--multiscale-iterations", bad])
        assert "--multiscale-iterations" in capsys.readouterr().err


def test_figure12_benchmark_pairs_each_committed_model_with_the_schedule_its_run_trained_it_with():
    from benchmarks import bench_unregistered_figure12 as figure12
    from benchmarks.common import RESULTS

    models = figure12.models()
    assert list(models) == list(figure12.VARIANTS)
    for label, (params, config) in models.items():
        _, schedule, run = figure12.VARIANTS[label]
        trained = json.loads((RESULTS / run / "results.json").read_text())["config"]["train"]
        assert config.network.multi_scale == (schedule is not None)
        if schedule is not None:
            assert tuple(config.multiscale_iterations) == tuple(trained["multiscale_iterations"]) == schedule
            assert config.network.coarse_heads == trained["network"].get("coarse_heads", "direct")
            assert label.endswith(f"({config.network.coarse_heads})")


def test_plot_has_a_bar_per_method_and_group_inside_its_axis_and_room_for_every_label():
    summary = {"by_category": {}, "by_level": {"n1": {"noisy": 2.0, "chamfer + multi-scale 80-20-20 (residual)": 1.0}},
               "overall": {"noisy": 2.0, "chamfer + multi-scale 80-20-20 (residual)": 1.0}}
    svg = evaluation.svg_plot(summary, "title")
    width = float(re.search(r'<svg [^>]*width="([\d.]+)"', svg).group(1))
    axis_end = float(re.search(r'<line x1="50" y1="300" x2="([\d.]+)"', svg).group(1))
    bars = [(float(x), float(w), float(h)) for x, w, h in
            re.findall(r'<rect x="([\d.]+)" y="[\d.]+" width="(14)" height="([\d.]+)"', svg)]
    assert len(bars) == 4  # two methods in two groups (n1, all)
    assert max(x + w for x, w, _ in bars) <= axis_end <= max(x + w for x, w, _ in bars) + 30
    # Heights are in proportion, on an axis 260 px tall whose top is 1.1 x the largest value.
    assert sorted(h for *_, h in bars) == pytest.approx([260 / 2.2, 260 / 2.2, 520 / 2.2, 520 / 2.2], abs=0.1)
    label = "chamfer + multi-scale 80-20-20 (residual)"
    label_x = float(re.search(r'<text x="([\d.]+)" y="[\d.]+">' + re.escape(label), svg).group(1))
    assert label_x + 6 * len(label) <= width
