"""bench_generalisation's per-mesh measure on analytic cases."""

import jax
import numpy as np
import pytest
import trimesh

from benchmarks import bench_generalisation
from benchmarks.bench_clean_input import normals_graph_and_creases
from jaxdenoise import unet

CONFIG = unet.UNetConfig(widths=(8, 16, 16), head_width=32, m=4)


@pytest.fixture(scope="module")
def params():
    return unet.init_params(jax.random.PRNGKey(0), CONFIG)


def test_on_clean_input_the_noisy_error_is_zero_and_the_ratio_is_the_models_over_the_filters(params):
    cube = trimesh.creation.box().subdivide().subdivide()
    errors = bench_generalisation.errors_on(params, CONFIG, normals_graph_and_creases(cube), cube.copy())
    assert errors["noisy"] == pytest.approx(0.0, abs=1e-4)
    # A mean filter blurs the cube's creases, so its error is positive and the ratio defined.
    assert errors["best_mean_filter"] > 1.0
    assert errors["ratio_to_best_mean_filter"] == pytest.approx(errors["raw_normals"] / errors["best_mean_filter"])
    assert {"raw_normals_near_creases", "best_mean_filter_near_creases"} <= errors.keys()
    assert errors["best_mean_filter_near_creases"] > errors["best_mean_filter"]


def test_a_plane_the_filter_restores_exactly_has_no_ratio_and_no_creases(params):
    grid = np.stack(np.meshgrid(np.arange(6.0), np.arange(6.0)), -1).reshape(-1, 2)
    plane = trimesh.Trimesh(np.c_[grid, np.zeros(len(grid))], _grid_faces(6), process=False)
    errors = bench_generalisation.errors_on(params, CONFIG, normals_graph_and_creases(plane), plane.copy())
    assert errors["best_mean_filter"] == pytest.approx(0.0, abs=1e-4)
    assert errors["ratio_to_best_mean_filter"] is None
    assert "raw_normals_near_creases" not in errors


def _grid_faces(n: int) -> np.ndarray:
    faces = []
    for i in range(n - 1):
        for j in range(n - 1):
            a, b, c, d = i * n + j, i * n + j + 1, (i + 1) * n + j, (i + 1) * n + j + 1
            faces += [(a, b, d), (a, d, c)]
    return np.array(faces)


def test_an_unknown_level_is_refused_by_name(capsys):
    with pytest.raises(SystemExit) as stop:
        bench_generalisation.main(["--levels", "n1,n9"])
    assert stop.value.code == 2
    assert "n9" in capsys.readouterr().err


@pytest.mark.parametrize("argv, word", [(["--steps", "0"], "--steps"), (["--learning-rate", "-1"], "--learning-rate"),
                                        (["--filter-blend", "-1"], "--filter-blend")])
def test_fit_capacity_refuses_a_run_that_cannot_train(argv, word, capsys):
    from benchmarks import bench_fit_capacity

    with pytest.raises(SystemExit) as stop:
        bench_fit_capacity.main(argv)
    assert stop.value.code == 2
    assert word in capsys.readouterr().err


def test_fit_capacity_names_a_mesh_that_is_not_a_training_mesh(shared_meshes, capsys):
    from benchmarks import bench_fit_capacity

    with pytest.raises(SystemExit) as stop:
        bench_fit_capacity.main(["--meshes", "joint"])  # a test mesh: never trained on
    assert stop.value.code == 2
    assert "joint" in capsys.readouterr().err


def test_fit_capacity_will_not_add_a_blend_to_a_model_that_already_blends(shared_meshes, tmp_path, capsys):
    from benchmarks import bench_fit_capacity
    from jaxdenoise import weights

    config = unet.UNetConfig(filter_blend=2)
    path = weights.save_model(tmp_path / "blending.msgpack", unet.init_params(jax.random.key(0), config), config)
    with pytest.raises(SystemExit) as stop:
        bench_fit_capacity.main(["--model", str(path), "--filter-blend", "4"])
    assert stop.value.code == 2
    assert "already blends 2 passes" in capsys.readouterr().err


def test_fit_capacity_names_its_results_after_the_network_so_no_kind_overwrites_another():
    from benchmarks.bench_fit_capacity import results_name

    plain = unet.UNetConfig()
    names = [results_name(plain), results_name(plain.replace(filter_blend=4)),
             results_name(plain.replace(filter_blend=4, blend_bilateral=5))]
    assert names == ["fit_capacity", "fit_capacity_blend4", "fit_capacity_blend4_bilateral5"]


def test_holding_back_more_meshes_than_there_are_is_refused_with_the_numbers(shared_meshes, capsys):
    with pytest.raises(SystemExit) as stop:
        bench_generalisation.main(["--validation-meshes", "500"])
    assert stop.value.code == 2
    assert "500" in capsys.readouterr().err
