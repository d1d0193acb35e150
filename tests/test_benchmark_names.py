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


@pytest.mark.parametrize("option", ["--counts", "--iterations"])
@pytest.mark.parametrize("counts", ["0,4", "-1", "two"])
def test_counts_below_one_or_not_numbers_are_refused(option, counts, capsys):
    with pytest.raises(SystemExit) as stop:
        bench_inference_options.main([option, counts])
    assert stop.value.code == 2
    assert option in capsys.readouterr().err
