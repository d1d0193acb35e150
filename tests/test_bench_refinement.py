"""The adaptive rule's search in ``bench_refinement``: exact on a case with a known answer, and
its leave-one-mesh-out score counts a rule only on meshes it was not chosen on."""

import numpy as np
import pytest

from benchmarks.bench_refinement import adaptive_errors, best_adaptive, best_single, left_out_means
from jaxdenoise import refinement


def test_the_search_finds_the_split_that_separates_two_kinds_of_case():
    # Cases above a share of 0.5 are best with setting 1, the others with setting 2; setting 0 is
    # the best single setting.
    shares = np.array([0.1, 0.2, 0.3, 0.6, 0.7, 0.9])
    errors = np.array([[2.0, 3.0, 1.0]] * 3 + [[2.0, 1.0, 3.0]] * 3)
    assert best_single(errors) == 0
    threshold, flat, general = best_adaptive(errors, shares)
    assert (flat, general) == (1, 2)
    assert threshold == pytest.approx(0.45)  # halfway between the shares on either side of the split
    np.testing.assert_array_equal(adaptive_errors(errors, shares, threshold, flat, general), np.ones(6))


def test_one_setting_for_all_is_among_the_rules_tried():
    shares = np.array([0.1, 0.5, 0.9])
    errors = np.array([[1.0, 2.0], [1.0, 2.0], [1.0, 2.0]])
    threshold, flat, general = best_adaptive(errors, shares)
    np.testing.assert_array_equal(adaptive_errors(errors, shares, threshold, flat, general), np.ones(3))


def test_leaving_a_mesh_out_scores_it_with_a_rule_chosen_without_it():
    # Meshes a, c, d are best with setting 0; only b, the flattest, with setting 1. On all four the
    # adaptive rule gives b its own setting (mean 0); chosen without b, no rule can.
    shares = np.array([0.2, 0.8, 0.4, 0.6])
    groups = np.array(["a", "b", "c", "d"])
    errors = np.array([[0.0, 3.0], [2.0, 0.0], [0.0, 3.0], [0.0, 3.0]])
    threshold, flat, general = best_adaptive(errors, shares)
    assert adaptive_errors(errors, shares, threshold, flat, general).mean() == 0.0
    single, adaptive = left_out_means(errors, shares, groups)
    assert single == 0.5 and adaptive == 0.5


def test_the_summary_scores_each_case_at_the_setting_its_flat_share_picks():
    from benchmarks.bench_refinement import label
    from benchmarks.summary import adaptive_distance

    flat = dict(sigma_spatial=2.0, sigma_range=0.3, normal_iterations=3, vertex_iterations=15)
    rows = [{"metric": "flat_share", "mesh": "cube", "level": "n1", "value": 0.8},
            {"metric": "flat_share", "mesh": "bunny", "level": "n1", "value": 0.1}]
    for mesh, here in (("cube", {"none": 5.0, label(flat): 1.0}), ("bunny", {"none": 2.0, label(flat): 9.0})):
        rows += [{"metric": "vertex_distance", "mesh": mesh, "level": "n1", "refinement": k, "value": v}
                 for k, v in here.items()]
    assert adaptive_distance(rows, dict(threshold=0.5, flat=flat, general=None)) == (1.0 + 2.0) / 2


def test_by_level_each_case_takes_the_setting_its_file_chose_for_its_share():
    from benchmarks.bench_refinement import label, level_means

    flat = dict(sigma_spatial=2.0, sigma_range=0.3, normal_iterations=3, vertex_iterations=15)
    general = dict(sigma_spatial=2.0, sigma_range=0.6, normal_iterations=1, vertex_iterations=5)
    rows = [{"metric": "adaptive_angular_error_mean", "threshold": 0.5, "flat": flat, "general": general}]
    # (mesh, level, share, {setting: error}): the cube is flat, the bunny is not.
    for mesh, level, share, flat_error, general_error, none in (("cube", "n1", 0.8, 1.0, 4.0, 6.0),
                                                                ("bunny", "n1", 0.1, 7.0, 3.0, 5.0),
                                                                ("cube", "n3", 0.6, 2.0, 9.0, 8.0)):
        rows.append({"metric": "flat_share", "mesh": mesh, "level": level, "value": share})
        rows += [{"metric": "angular_error", "mesh": mesh, "level": level, "refinement": k, "value": v}
                 for k, v in ((label(flat), flat_error), (label(general), general_error), ("none", none))]
    assert level_means(rows) == {"n1": {"adaptive": 2.0, "none": 5.5}, "n3": {"adaptive": 2.0, "none": 8.0}}
    # Over some meshes only: the bunny's n1 case alone.
    assert level_means(rows, {"bunny"}) == {"n1": {"adaptive": 3.0, "none": 5.0}}


def test_the_held_back_meshes_are_the_ones_training_holds_back():
    from benchmarks.bench_refinement import held_back

    # The 24 CNR training meshes in any order: the split goes by sorted name, as the loader's.
    names = ["abc_00000006", "abc_00007974", "airplane", "arm", "broken_bullet", "bumpy_cube", "bumpy_sphere", "bunny",
             "cad", "camelhead", "casting", "cheburashka", "dragon", "elephant", "face", "fandisk", "homer", "horse",
             "julius", "max_planck", "rockerarm", "sheep", "spot", "three_holes"]
    assert held_back(names[::-1]) == ["cad", "casting", "sheep"]


def test_a_rule_per_level_takes_each_level_its_own_setting_where_one_rule_cannot():
    from benchmarks.bench_refinement import label, level_rules

    light = dict(sigma_spatial=2.0, sigma_range=0.6, normal_iterations=1, vertex_iterations=5)
    strong = dict(sigma_spatial=2.0, sigma_range=0.3, normal_iterations=3, vertex_iterations=15)
    # Every case has the same flat share, so one rule for all levels is one setting: strong, whose
    # sum (2 + 1 per mesh) beats light's (1 + 3). At n1 light is best, at n3 strong.
    rows = []
    for mesh in ("a", "b", "c"):
        for level, light_error, strong_error in (("n1", 1.0, 2.0), ("n3", 3.0, 1.0)):
            rows.append({"metric": "flat_share", "mesh": mesh, "level": level, "value": 0.5})
            rows += [{"metric": "angular_error", "mesh": mesh, "level": level, "refinement": label(setting),
                      "value": value, **(setting or {})}
                     for setting, value in ((None, 9.0), (light, light_error), (strong, strong_error))]
    rules = level_rules(rows)
    assert rules["n1"]["level_rule"] == rules["n1"]["level_rule_left_out"] == 1.0
    assert rules["n1"]["adaptive_left_out"] == 2.0
    assert rules["n3"]["level_rule"] == rules["n3"]["adaptive_left_out"] == 1.0
    # One share for all: every case lies above the threshold, so the flat setting is the level's.
    assert rules["n1"]["flat"] == light and rules["n3"]["flat"] == strong
    # denoise's rule is these two settings; a share of 0.5 is above its threshold, so strong.
    assert (refinement.ADAPTIVE["flat"], refinement.ADAPTIVE["general"]) == (strong, light)
    assert rules["n1"]["product_rule"] == 2.0 and rules["n3"]["product_rule"] == 1.0


@pytest.mark.parametrize("argv, says", [
    (["--by-level", "refinement_train", "--name", "x", "--model", "m.msgpack"], "runs no model"),
    (["--by-level", "refinement_train", "--name", "x", "--split", "fit"], "runs no model"),
    (["--by-level", "refinement_train"], "give --name"),
    (["--by-level", "no_such_refinement_file", "--name", "x"], "no results file"),
    (["--levels", "n2"], "give --name"),
    (["--grid", "wide"], "give --name"),
    (["--by-level", "refinement_train", "--name", "x", "--grid", "wide"], "runs no model"),
    (["--by-level", "refinement_train", "--name", "x", "--levels", "n2"], "runs no model"),
])
def test_by_level_usage_errors_are_refused_before_any_work(argv, says, capsys):
    from benchmarks import bench_refinement

    with pytest.raises(SystemExit) as stop:
        bench_refinement.main(argv)
    assert stop.value.code == 2 and says in capsys.readouterr().err


def test_the_wide_grid_holds_the_standard_one_and_steps_past_each_of_its_edges():
    from benchmarks.bench_refinement import GRID, GRID_WIDE, settings

    wide = settings(GRID_WIDE)
    assert all(setting in wide for setting in settings())
    for key, values in GRID.items():
        beyond = [v for v in GRID_WIDE[key] if v < min(values) or v > max(values)]
        assert beyond and all(v in GRID_WIDE[key] for v in values), key
    # Every setting denoise's rules use can be chosen on either grid.
    for rule in (refinement.ADAPTIVE,):
        assert rule["flat"] in wide and rule["general"] in wide
