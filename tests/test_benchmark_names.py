"""Benchmarks' ``--name NAME`` options write benchmarks/results/NAME.json and nothing else."""

import pytest

from benchmarks import (bench_clean_input, bench_generalisation, bench_head_refit, bench_inference_options,
                        bench_multiscale_pooled, bench_refinement, bench_unregistered_figure12)
from jaxdenoise import refinement


@pytest.mark.parametrize("bench", [bench_clean_input, bench_generalisation, bench_head_refit, bench_inference_options,
                                   bench_refinement, bench_unregistered_figure12])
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


@pytest.mark.parametrize("settings", ["sign", "random0", "random", "none,rotate"])
def test_unknown_averaging_settings_are_refused(settings, capsys):
    with pytest.raises(SystemExit) as stop:
        bench_inference_options.main(["--averaging", settings])
    assert stop.value.code == 2
    assert "--averaging" in capsys.readouterr().err


@pytest.mark.parametrize("schedule", ["80-20", "80-20-20-20", "5--1-15", "5-5-0", "a-b-c", "80,20,20"])
def test_multiscale_schedules_that_are_not_three_counts_ending_above_zero_are_refused(schedule, capsys):
    with pytest.raises(SystemExit) as stop:
        bench_multiscale_pooled.main(["--schedules", schedule])
    assert stop.value.code == 2
    assert "--schedules" in capsys.readouterr().err


def test_multiscale_schedules_parse_and_the_papers_keep_their_committed_names():
    assert bench_multiscale_pooled.schedules("80-20-20,0-0-15") == [(80, 20, 20), (0, 0, 15)]
    assert bench_multiscale_pooled.method_name((80, 20, 20)) == "multi_scale_pooled"
    assert bench_multiscale_pooled.method_name((20, 20, 60)) == "multi_scale_pooled_20_20_60"
    assert bench_multiscale_pooled.method_name(60) == "single_scale"
    assert bench_multiscale_pooled.method_name(120) == "single_scale_120"


@pytest.mark.parametrize("argv, said", [(["--split", "train", "--meshes", "joint"], "--split train runs on every training mesh"),
                                        (["--split", "train", "--procedural"], "--procedural uses"),
                                        (["--procedural", "--meshes", "joint"], "--procedural uses")])
def test_multiscale_options_that_name_two_sets_of_cases_are_refused(argv, said, capsys):
    with pytest.raises(SystemExit) as stop:
        bench_multiscale_pooled.main(argv)
    assert stop.value.code == 2
    assert said in capsys.readouterr().err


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
