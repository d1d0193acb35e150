"""The product benchmarks' command lines: ``--name NAME`` writes benchmarks/results/NAME.json and
nothing else, bad options are refused before any work, and ``--help`` runs nothing; and the
quality bars they share."""

import importlib

import pytest

from benchmarks import bench_clean_input, bench_inference_options, bench_quality, bench_refinement, bench_unregistered_figure12
from jaxdenoise import refinement


@pytest.mark.parametrize("bench", [bench_clean_input, bench_inference_options, bench_quality, bench_refinement,
                                   bench_unregistered_figure12])
@pytest.mark.parametrize("name", ["../outside", "", "sub/dir", "two words"])
def test_a_results_name_with_a_folder_or_nothing_in_it_is_refused(bench, name, capsys):
    with pytest.raises(SystemExit) as stop:
        bench.main(["--name", name])
    assert stop.value.code == 2
    assert "is not a results name" in capsys.readouterr().err


@pytest.mark.parametrize("counts", ["0,4", "-1", "two"])
def test_iteration_counts_below_one_or_not_numbers_are_refused(counts, capsys):
    with pytest.raises(SystemExit) as stop:
        bench_inference_options.main(["--iterations", counts])
    assert stop.value.code == 2
    assert "--iterations" in capsys.readouterr().err


@pytest.mark.parametrize("settings", ["sign", "random8", "random", "none,rotate"])
def test_unknown_averaging_settings_are_refused(settings, capsys):
    with pytest.raises(SystemExit) as stop:
        bench_inference_options.main(["--averaging", settings])
    assert stop.value.code == 2
    assert "--averaging" in capsys.readouterr().err


@pytest.mark.parametrize("bench", ["bench_quality", "bench_refinement"])
def test_a_multi_scale_model_is_refused_where_the_single_scale_update_would_score_it(bench, tmp_path, capsys):
    import importlib

    import jax

    from benchmarks.common import meshes_dir
    from jaxdenoise import unet, weights

    if meshes_dir() is None:
        pytest.skip("reference meshes not found: the benchmark stops before loading the model")
    network = unet.UNetConfig(widths=(4, 4, 4), head_width=8, multi_scale=True)
    path = weights.save_model(tmp_path / "multi.msgpack", unet.init_params(jax.random.key(0), network), network)
    with pytest.raises(SystemExit) as stop:
        importlib.import_module(f"benchmarks.{bench}").main(["--model", str(path), "--name", "test_refused"])
    assert stop.value.code == 2
    assert "multi-scale network" in capsys.readouterr().err


def test_the_refinement_grid_holds_the_default_and_none_first():
    grid = bench_refinement.settings()
    assert grid[0] is None and bench_refinement.label(None) == "none"
    assert refinement.REFINEMENT in grid
    assert len(grid) == 1 + len({bench_refinement.label(g) for g in grid[1:]})


PRODUCT = ["bench_baselines", "bench_clean_input", "bench_coarsening", "bench_core", "bench_inference_options",
           "bench_multiscale_toy", "bench_network", "bench_quality", "bench_refinement", "bench_train",
           "bench_unregistered_figure12", "bench_unregistered_step", "bench_vertex_update", "render_scans"]


@pytest.mark.parametrize("bench", PRODUCT)
def test_help_says_what_the_benchmark_does_and_runs_nothing(bench, capsys):
    with pytest.raises(SystemExit) as stop:
        importlib.import_module(f"benchmarks.{bench}").main(["--help"])
    assert stop.value.code == 0
    assert "usage:" in capsys.readouterr().out


@pytest.mark.parametrize("argv", [["--frame-rotations", "8"], ["--frame-averaging", "random"]])
def test_the_quality_benchmark_has_no_random_frame_averaging(argv, capsys):
    with pytest.raises(SystemExit) as stop:
        bench_quality.main(argv)
    assert stop.value.code == 2


def test_a_baseline_scored_as_the_model_is_level_with_itself_on_every_bar():
    """The bars from the committed baselines.json: the best baseline's own rows, scored as a
    model's, are at ratio 1 to it (so not under 0.85 of it) and not below it on the real pairs."""
    from benchmarks import quality_bars

    results = quality_bars.baselines_results()
    names = sorted({r["mesh"] for r in results["rows"] if r["source"] == "fresh"})
    best, _ = quality_bars.baseline_means(names)
    assert set(best) == set(quality_bars.LEVELS)
    name = best["n2"][0]
    rows = [r for r in results["rows"] if r["metric"] == "angular_error" and r["baseline"] == name]
    bars = {(r["metric"], r["level"], r["mesh"]): r for r in quality_bars.bars(rows, names)}
    fresh = bars["bar_fresh_vs_best_baseline", "n2", "all"]
    assert fresh["best_baseline"] == name and fresh["ratio"] == pytest.approx(1.0) and not fresh["met"]
    real = [r for (metric, _, _), r in bars.items() if metric == "bar_real_pair_vs_every_baseline"]
    assert len(real) == 2 and not any(r["met"] for r in real)
    assert ("bar_paper_n2_meshes", "n2", ",".join(quality_bars.PAPER_N2)) in bars


def test_the_bundled_model_is_named_by_the_sha256_of_its_file():
    from benchmarks import quality_bars
    from jaxdenoise import weights

    if weights.bundled_bytes() is None:
        pytest.skip("no bundled model in this checkout")
    _, config, about = quality_bars.model_and_about(None)
    assert about["sha256"] == weights.sha256() and about["model"].startswith("bundled")
    assert not config.multi_scale


def test_the_summary_has_a_section_for_each_committed_results_file():
    from benchmarks import summary
    from benchmarks.common import RESULTS

    text = summary.render()
    for path in sorted(RESULTS.glob("*.json")):
        assert f"`{path.name}`" in text, f"RESULTS.md would not show {path.name}"
    assert "do not edit by hand" in text


def test_a_research_arm_s_wall_time_says_when_it_covers_only_some_of_its_steps():
    from benchmarks.summary import wall_minutes

    assert wall_minutes({"value": 600.0, "steps": 1500, "timed_steps": 1500}) == "10"
    assert wall_minutes({"value": 600.0, "steps": 1500}) == "10"  # rows from before timed_steps
    assert wall_minutes({"value": 4410.8, "steps": 20000, "timed_steps": 12634}) == "74 (12,634 of 20,000 steps timed)"


def test_a_subset_keeps_the_names_given_and_refuses_an_unknown_one_naming_the_known():
    from benchmarks.common import subset

    assert subset(None, ["b", "a"], "--test-meshes") == ["a", "b"]
    assert subset("b, a", ["a", "b", "c"], "--test-meshes") == ["b", "a"]
    with pytest.raises(ValueError, match="--test-meshes: no mesh named fandsk; the meshes are a, b"):
        subset("a,fandsk", ["a", "b"], "--test-meshes")
    with pytest.raises(ValueError, match="no mesh named ','"):
        subset(",", ["a"], "--test-meshes")


@pytest.mark.parametrize("bench", ["bench_quality", "bench_clean_input", "bench_strong_noise"])
def test_an_unknown_test_mesh_is_refused_before_any_work(bench, capsys):
    from benchmarks.common import meshes_dir

    if meshes_dir() is None:
        pytest.skip("the reference meshes are not here")
    module = importlib.import_module(f"benchmarks.{bench}")
    with pytest.raises(SystemExit) as stop:
        module.main(["--test-meshes", "joint,no_such_mesh"])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert "no mesh named no_such_mesh" in err and "joint" in err
