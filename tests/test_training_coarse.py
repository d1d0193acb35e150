"""``jaxdenoise.training.coarse``: coarse versions of training meshes and the examples drawn on them."""

import numpy as np
import pytest
import trimesh

from jaxdenoise import mesh
from jaxdenoise.training.coarse import MIN_FACES, coarse_version
from jaxdenoise.training.examples import ExampleSource, training_mesh
from tests.helpers import tiny_train_config


def _box(subdivisions=4):
    box = trimesh.creation.box(extents=(1.0, 0.8, 0.6))
    for _ in range(subdivisions):
        box = box.subdivide()
    noisy = trimesh.Trimesh(box.vertices * 1.01, box.faces, process=False)  # a stand-in "real" file
    return training_mesh("box", box, {"n2": noisy}, category="cad")


def test_a_coarse_box_keeps_its_planes_and_creases_and_the_input_is_left_alone():
    fine = _box()  # 3,072 faces
    before = fine.vertices.copy(), fine.faces.copy()
    coarse = coarse_version(fine, 0.25)
    np.testing.assert_array_equal(fine.vertices, before[0])
    np.testing.assert_array_equal(fine.faces, before[1])
    assert coarse.name == "box_coarse" and coarse.category == "cad" and coarse.noisy == {} and coarse.levels is None
    assert 0.2 * fine.n_faces <= coarse.n_faces <= 0.3 * fine.n_faces
    # Quadric collapse keeps flat sides flat and corners where they are: every face of the coarse
    # box lies in one of the six sides, and its normal is that side's.
    normals, areas = mesh.face_normals_and_areas(coarse.vertices, coarse.faces)
    assert (areas > 0).all()
    np.testing.assert_allclose(np.abs(normals).max(axis=1), 1.0, atol=1e-9)
    half = np.array([0.5, 0.4, 0.3])
    on_a_side = np.isclose(np.abs(coarse.vertices), half, atol=1e-9).any(axis=1)
    assert on_a_side.all() and np.all(np.abs(coarse.vertices) <= half + 1e-9)
    for corner in np.array(np.meshgrid(*[[-1, 1]] * 3)).reshape(3, -1).T * half:
        assert np.linalg.norm(coarse.vertices - corner, axis=1).min() < 1e-9
    # Faces keep their outward orientation (the normal points away from the centre).
    centres = coarse.vertices[coarse.faces].mean(axis=1)
    assert (np.sum(normals * centres, axis=1) > 0).all()


def test_a_coarse_version_under_the_smallest_size_is_refused_with_its_numbers():
    with pytest.raises(ValueError, match=rf"box: its coarse version at ratio 0.05 has \d+ faces \(of 3072\), under {MIN_FACES}"):
        coarse_version(_box(), 0.05)
    with pytest.raises(ValueError, match=r"coarse ratio must lie in \(0, 1\), got 1.5"):
        coarse_version(_box(), 1.5)


def test_coarse_examples_are_drawn_on_the_coarse_mesh_with_fresh_noise_and_a_run_without_them_is_unchanged():
    fine = _box()
    config = tiny_train_config(levels=("n2",), patch_faces=5_000, real_noisy_fraction=1.0)
    coarse_faces = coarse_version(fine, 0.25).n_faces
    everything = ExampleSource([fine], config.replace(coarse_fraction=1.0))
    examples = [everything.build(k) for k in range(3)]
    for example in examples:
        assert example.name == "box_coarse" and example.source == "fresh" and example.n_faces == coarse_faces
        # Noise at n2 of the coarse mesh's own edge length moved its normals.
        assert np.abs(example.features[example.valid, :3] - example.targets[example.valid]).max() > 1e-2
    none = ExampleSource([fine], config)
    plain = none.build(0)
    assert plain.name == "box" and plain.source == "real" and plain.n_faces == fine.n_faces
    assert not none._coarse  # no coarse version is made for a run that never draws one
    half = ExampleSource([fine], config.replace(coarse_fraction=0.5))
    names = {half.build(k).name for k in range(16)}
    assert names == {"box", "box_coarse"}
