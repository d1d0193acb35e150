"""Benchmarks' ``--name NAME`` options write benchmarks/results/NAME.json and nothing else."""

import pytest

from benchmarks import bench_clean_input, bench_generalisation, bench_inference_options


@pytest.mark.parametrize("bench", [bench_clean_input, bench_generalisation, bench_inference_options])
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
