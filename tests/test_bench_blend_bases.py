"""bench_blend_bases: the head's bases scored face by face in the caller's face order, exact on
clean input where they must be, split near and away from creases, and bad levels refused."""

import numpy as np
import pytest
import trimesh

from benchmarks import bench_blend_bases
from benchmarks.common import meshes_dir
from jaxdenoise import mesh, noise


def _box():
    box = trimesh.creation.box().subdivide().subdivide()  # 192 faces, flat sides, 90-degree creases
    return np.asarray(box.vertices, dtype=np.float64), np.asarray(box.faces)


def test_on_a_clean_box_the_noisy_basis_is_exact_and_means_blur_only_the_creases():
    vertices, faces = _box()
    truth = mesh.face_normals_and_areas(vertices, faces)[0]
    errors = bench_blend_bases.basis_errors(vertices, faces, truth)
    names = bench_blend_bases.basis_names()
    assert errors.shape == (len(faces), len(names))
    assert np.abs(errors[:, names.index("noisy")]).max() < 1e-3
    # A face whose neighbours all lie in its own side keeps its normal under a mean; a face at an
    # edge of the box mixes two sides.
    mean1 = errors[:, names.index("mean1")]
    assert mean1.max() > 10 and np.isclose(mean1.min(), 0, atol=1e-3)


def test_the_errors_follow_the_callers_face_order():
    vertices, faces = _box()
    noisy = vertices + noise.displacements(vertices, faces, 0.2, rng=3)
    truth = mesh.face_normals_and_areas(vertices, faces)[0]
    errors = bench_blend_bases.basis_errors(noisy, faces, truth)
    order = np.random.default_rng(0).permutation(len(faces))
    shuffled = bench_blend_bases.basis_errors(noisy, faces[order], truth[order])
    # The noisy normal is per face, whatever the graph's order; the filtered ones depend on the
    # graph only, which the order does not change.
    np.testing.assert_allclose(shuffled, errors[order], atol=1e-3)


def test_parts_split_the_faces_into_near_and_away():
    errors = np.array([[3.0, 1.0], [2.0, 5.0], [4.0, 4.0]])
    near = np.array([True, False, False])
    split = bench_blend_bases.parts(errors.min(axis=1), near)
    assert split == {"all": pytest.approx(7 / 3), "near": 1.0, "away": 3.0}


def test_levels_are_the_papers_names_or_strengths():
    assert bench_blend_bases.level_of("n2") == "n2"
    assert bench_blend_bases.level_of("0.45") == 0.45
    for bad in ("n4", "0", "-0.1", "nan"):
        with pytest.raises(ValueError, match="n1, n2, n3 or a strength"):
            bench_blend_bases.level_of(bad)


def test_a_bad_level_is_refused_before_any_work(capsys):
    with pytest.raises(SystemExit) as stop:
        bench_blend_bases.main(["--levels", "n1,heavy"])
    assert stop.value.code == 2 and "--levels" in capsys.readouterr().err


def test_negative_channel_scales_are_refused_before_any_work(capsys):
    with pytest.raises(SystemExit) as stop:
        bench_blend_bases.main(["--channel-scales", "0.8,-1"])
    assert stop.value.code == 2 and "--channel-scales" in capsys.readouterr().err


@pytest.mark.parametrize("options, words", [(["--meshes", "cad,nosuch"], "no mesh named nosuch"),
                                            (["--models", "no/such/model.msgpack"], "no file at no/such")])
def test_an_unknown_mesh_or_a_missing_model_is_refused_before_any_work(options, words, capsys):
    if meshes_dir() is None:
        pytest.skip("the reference meshes are not here")
    with pytest.raises(SystemExit) as stop:
        bench_blend_bases.main(options)
    assert stop.value.code == 2 and words in capsys.readouterr().err
