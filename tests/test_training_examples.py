"""``jaxdenoise.training.examples``: training meshes, examples, their sources and the pool."""

import numpy as np
import pytest
import trimesh

from jaxdenoise import features, mesh, noise, noise_level, patches
from jaxdenoise.facet_graph import facet_graph
from jaxdenoise.training.config import TrainConfig
from jaxdenoise.training.examples import (ExamplePool, ExampleSource, TrainingMesh, crease_angles, make_example,
                                          manifest_categories, scan_training_meshes, split_validation, training_mesh,
                                          validation_examples)
from tests.helpers import tiny_train_config


@pytest.fixture(scope="module")
def ico():
    return training_mesh("ico", trimesh.creation.icosphere(3))  # 1280 faces


@pytest.fixture(scope="module")
def small():
    return training_mesh("small", trimesh.creation.icosphere(2))  # 320 faces


def test_example_targets_are_clean_normals_and_padding_is_zero(ico):
    offset = noise.displacements(ico.vertices, ico.faces, 0.3, rng=0)
    example = make_example(ico.vertices + offset, ico.vertices, ico.faces)
    n = example.n_faces
    assert n == 1280 and example.valid.size == n
    np.testing.assert_allclose(np.linalg.norm(example.targets[:n], axis=1), 1.0, atol=1e-5)
    assert not example.targets[n:].any() and not example.features[n:].any()
    # The noise moved the input normals away from the targets.
    assert np.mean(np.sum(example.features[:n, :3] * example.targets[:n], axis=1)) < 0.999
    # The inputs are inference's (the same preprocessing), and row k's target is row k's face.
    prepared = mesh.prepare(trimesh.Trimesh(ico.vertices + offset, ico.faces, process=False))
    inputs = features.network_inputs(prepared.vertices, prepared.faces)
    np.testing.assert_array_equal(example.features, inputs.features)
    clean = mesh.face_normals_and_areas(ico.vertices, ico.faces)[0][inputs.order]
    np.testing.assert_allclose(example.targets[:n], clean, atol=1e-6)


def test_a_patch_example_holds_those_faces_only(ico):
    face_ids = np.arange(0, 1280, 2)
    example = make_example(ico.vertices, ico.vertices, ico.faces, face_ids)
    assert example.n_faces == 640 and example.valid.size == 640
    # Clean input: the features' normals are the targets, in the same rows.
    np.testing.assert_allclose(example.features[:640, :3], example.targets[:640], atol=1e-5)


def test_a_border_channel_example_marks_the_mesh_s_border_not_its_patch_s_outline(ico, small):
    closed = make_example(ico.vertices, ico.vertices, ico.faces, np.arange(400), border_channel=True)
    assert closed.features.shape[1] == 7 and not closed.features[:, 6].any()  # a patch of a closed mesh
    keep = np.flatnonzero(mesh.face_barycentres(small.vertices, small.faces)[:, 2] < 0.3)
    faces = small.faces[keep]  # an open cap
    face_ids = np.arange(0, len(faces), 2)
    example = make_example(small.vertices, small.vertices, faces, face_ids, border_channel=True)
    sub_vertices, sub_faces, _ = patches.submesh(small.vertices, faces, face_ids)
    order = features.network_inputs(sub_vertices, sub_faces).order
    expected = mesh.border_faces(faces)[face_ids][order]
    assert 0 < expected.sum() < mesh.border_faces(faces[face_ids]).sum()
    np.testing.assert_array_equal(example.features[:example.n_faces, 6], expected.astype(np.float32))


def test_a_noise_channel_example_holds_its_own_noise_estimate_near_zero_when_clean(ico):
    face_ids = np.arange(0, 1280, 2)
    clean = make_example(ico.vertices, ico.vertices, ico.faces, face_ids, noise_channel=True)
    # A clean coarse sphere reads a third of n1's 0.45 at most.
    assert clean.features.shape[1] == 7 and float(np.abs(clean.features[:clean.n_faces, 6]).max()) < 0.15
    offset = noise.displacements(ico.vertices, ico.faces, 0.2, rng=3)
    noisy = make_example(ico.vertices + offset, ico.vertices, ico.faces, face_ids, noise_channel=True)
    # The estimate of the example's own faces, in the frame inference normalises into.
    prepared = mesh.prepare(trimesh.Trimesh(ico.vertices + offset, ico.faces, process=False))
    sub_vertices, sub_faces, _ = patches.submesh(prepared.vertices, prepared.faces, face_ids)
    expected = noise_level.noise_channel(sub_vertices, sub_faces)
    assert expected > 0.4
    np.testing.assert_allclose(noisy.features[:noisy.n_faces, 6], expected, rtol=1e-6)
    assert not noisy.features[noisy.n_faces:].any()
    plain = make_example(ico.vertices + offset, ico.vertices, ico.faces, face_ids)
    np.testing.assert_array_equal(noisy.features[:, :6], plain.features)
    # A patch of a closed clean box reads zero, as the whole box does: its cut outline is not
    # taken for a scan's border.
    box = trimesh.creation.box().subdivide().subdivide().subdivide()
    ids = patches.training_patch(facet_graph(np.asarray(box.faces)), 400, np.random.default_rng(0))
    sub_vertices, sub_faces, _ = patches.submesh(np.asarray(box.vertices), np.asarray(box.faces), ids)
    assert noise_level.noise_channel(sub_vertices, sub_faces) > 0.3  # alone, the patch looks open
    patch = make_example(box.vertices, box.vertices, box.faces, ids, noise_channel=True)
    assert not patch.features[:, 6].any()


def test_a_border_channel_network_gets_border_channel_examples(small):
    network = tiny_train_config().network.replace(border_channel=True, in_features=7)
    config = tiny_train_config(network=network)
    assert ExampleSource([small], config).build(0).features.shape[1] == 7
    assert validation_examples([small], config)[0].features.shape[1] == 7
    assert ExampleSource([small], tiny_train_config()).build(0).features.shape[1] == 6
    both = tiny_train_config().network.replace(border_channel=True, noise_channel=True, in_features=8)
    config = tiny_train_config(network=both)
    assert ExampleSource([small], config).build(0).features.shape[1] == 8
    assert validation_examples([small], config)[0].features.shape[1] == 8


def test_chamfer_examples_carry_the_noisy_mesh_in_network_order_and_clean_points(small):
    offset = noise.displacements(small.vertices, small.faces, 0.3, rng=1)
    example = make_example(small.vertices + offset, small.vertices, small.faces, chamfer_points=500)
    data, n, n_pad = example.unregistered, example.n_faces, example.features.shape[0]
    assert data.faces.shape == (n_pad, 3) and data.face_mask.sum() == n and not data.face_mask[n:].any()
    assert (data.faces[n:] == data.vertices.shape[0] - 1).all()
    # Row k of the faces is the face whose noisy normal is row k of the features.
    normals = mesh.face_normals_and_areas(data.vertices.astype(np.float64), data.faces[:n])[0]
    np.testing.assert_allclose(normals, example.features[:n, :3], atol=1e-4)
    assert data.target_points.shape == (500, 3) and data.target_mask.all()
    # In the noisy mesh's normalised frame: the clean sphere's points lie near its vertices.
    used = data.vertices[np.unique(data.faces[:n])]
    gaps = np.linalg.norm(data.target_points[:, None] - used[None], axis=-1).min(axis=1)
    assert gaps.min() > 0 and np.median(gaps) < 0.05
    # With vertex targets: one clean vertex per vertex of the example, padded and masked.
    vertices = make_example(small.vertices + offset, small.vertices, small.faces, chamfer_points=500,
                            chamfer_target="vertices").unregistered
    count = int(vertices.target_mask.sum())
    assert count == len(small.vertices) < vertices.target_points.shape[0] and not vertices.target_mask[count:].any()
    # Angle-loss examples carry none of this.
    assert make_example(small.vertices, small.vertices, small.faces).unregistered is None


def _subdivided_box():
    box = trimesh.creation.box()
    for _ in range(3):
        box = box.subdivide()
    return box  # 768 faces: flat sides with 90-degree edges


def test_crease_angles_are_90_degrees_along_the_edges_of_a_box_and_0_inside_its_sides():
    box = _subdivided_box()
    example = make_example(box.vertices, box.vertices, box.faces)
    crease = example.crease[example.valid]
    # A face touches an edge of the box when one of its vertices lies on two sides at once.
    on_sides = np.sum(np.isclose(np.abs(box.vertices), 0.5), axis=1)
    touching = (on_sides[box.faces] >= 2).any(axis=1)
    assert np.all(np.isin(np.round(crease, 3), [0.0, 90.0]))
    assert np.sum(crease > 45) == np.sum(touching)
    assert np.all(example.crease[example.n_faces:] == 0.0)
    np.testing.assert_array_equal(crease_angles(example.targets, example.hierarchy.graphs[0]), example.crease)


def test_training_mesh_refuses_noisy_versions_with_other_faces():
    sphere = trimesh.creation.icosphere(1)
    real = trimesh.Trimesh(sphere.vertices * 1.01, sphere.faces, process=False)
    m = training_mesh("ico", sphere, {"n2": real}, "smooth")
    assert m.n_faces == 80 and set(m.noisy) == {"n2"} and m.category == "smooth"
    flipped = trimesh.Trimesh(sphere.vertices, sphere.faces[:, ::-1], process=False)
    with pytest.raises(mesh.MeshError, match="ico n1: the noisy mesh does not share the original's faces"):
        training_mesh("ico", sphere, {"n1": flipped})


def test_split_validation_splits_names_as_it_splits_the_meshes_of_those_names():
    names = [f"mesh{i:02d}" for i in range(12)]
    meshes = [TrainingMesh(n, np.zeros((3, 3)), np.array([[0, 1, 2]])) for n in names]
    fit, held = split_validation(meshes, 3, seed=5)
    fit_names, held_names = split_validation(names, 3, seed=5)
    assert [m.name for m in fit] == fit_names and [m.name for m in held] == held_names
    assert len(held_names) == 3 and sorted(fit_names + held_names) == names
    assert split_validation(names, 3, seed=6)[1] != held_names
    assert split_validation(names, 0) == (names, [])
    with pytest.raises(ValueError, match="cannot hold back 12 of 12"):
        split_validation(names, 12)


def test_manifest_categories_reads_the_originals_from_the_manifest(tmp_path):
    (tmp_path / "train").mkdir()
    (tmp_path / "MANIFEST.tsv").write_text("path\tcategory\n"
                                           "synthetic/train/original/bunny.obj\tsmooth\n"
                                           "synthetic/train/noisy/bunny_n1.obj\tsmooth\n"
                                           "synthetic/train/original/fandisk.obj\tcad\n")
    # Found beside the folder or one above it.
    assert manifest_categories(tmp_path) == manifest_categories(tmp_path / "train") == {"bunny": "smooth",
                                                                                       "fandisk": "cad"}
    assert manifest_categories(tmp_path / "train" / "none") == {}


def test_example_seed_draws_new_examples_but_keeps_the_validation_draws(small):
    base = tiny_train_config(seed=3)
    drawn = lambda config, k: ExampleSource([small], config).build(k).features  # noqa: E731
    # Unset, or equal to the seed, it changes nothing; another value gives other noise.
    np.testing.assert_array_equal(drawn(base, 0), drawn(base.replace(example_seed=3), 0))
    assert not np.allclose(drawn(base, 0), drawn(base.replace(example_seed=4), 0))
    assert not np.allclose(drawn(base, 0), drawn(base, 1))
    # Validation examples depend on ``seed`` alone, so a later stage's validations compare.
    for a, b in zip(validation_examples([small], base), validation_examples([small], base.replace(example_seed=4))):
        np.testing.assert_array_equal(a.features, b.features)


def test_another_noise_kind_draws_fresh_noise_of_that_kind_even_where_a_real_file_exists(small):
    sphere = trimesh.creation.icosphere(2)
    real = trimesh.Trimesh(sphere.vertices * 1.01, sphere.faces, process=False)
    m = training_mesh("ico", sphere, {"n2": real})
    config = tiny_train_config(levels=("n2",), real_noisy_fraction=1.0)
    assert ExampleSource([m], config).build(0).source == "real"
    assert ExampleSource([m], config.replace(noise_kind="smooth")).build(0).source == "fresh"
    assert ExampleSource([m], config.replace(real_noisy_fraction=0.0)).build(0).source == "fresh"


def test_large_meshes_give_patches_and_are_drawn_by_size(ico, small):
    config = tiny_train_config(patch_faces=320)
    source = ExampleSource([ico, small], config)
    np.testing.assert_allclose(source.probabilities, [0.8, 0.2])  # 1280 / 320 patches against one
    built = [source.build(k) for k in range(4)]
    assert all(e.n_faces == 320 for e in built)
    assert {e.name for e in built} <= {"ico", "small"}
    with pytest.raises(ValueError, match="at least one mesh"):
        ExampleSource([], config)


def test_the_pool_at_a_step_follows_from_the_step_alone(small):
    # What makes a resumed run exact: a pool advanced to step s holds what a pool built at s holds.
    config = tiny_train_config(pool_size=2, refresh_every=1)
    source = ExampleSource([small], config)
    pool = ExamplePool(source, config)
    for step in range(4):
        pool.advance(step)
    fresh = ExamplePool(source, config, step=3)
    for a, b in zip(pool.slots, fresh.slots):
        np.testing.assert_array_equal(a.features, b.features)
    first = ExamplePool(source, config)
    assert not all(np.array_equal(a.features, b.features) for a, b in zip(first.slots, pool.slots))


def _box_mesh(name="box", category="cad"):
    box = trimesh.creation.box(extents=(1.0, 0.8, 0.6)).subdivide().subdivide().subdivide()
    return training_mesh(name, box, category=category)


def test_scan_training_meshes_are_drawn_at_their_one_level_from_their_stored_noise():
    (scan,) = scan_training_meshes([_box_mesh()], views=1, seed=0)
    assert scan.name == "box_scan0" and scan.category == "cad" and scan.levels == ("scan",)
    assert set(scan.noisy) == {"scan"} and scan.noisy["scan"].shape == scan.vertices.shape
    assert not np.allclose(scan.noisy["scan"], scan.vertices)  # the depth noise is there
    config = TrainConfig(levels=("n1", "n2"), patch_faces=100_000)
    source = ExampleSource([scan], config)
    for k in range(3):
        example = source.build(k)
        assert example.level == "scan" and example.source == "real"
    (validation,) = validation_examples([scan], config)
    assert validation.level == "scan" and validation.source == "real"


def test_meshes_without_their_own_levels_draw_as_they_always_did():
    """A run on ordinary meshes is unchanged by scans in the library: example k is the same."""
    config = TrainConfig(levels=("n1", "n2", "n3"), patch_faces=100_000)
    mesh_ = _box_mesh()
    first = ExampleSource([mesh_], config).build(5)
    again = ExampleSource([mesh_], config).build(5)
    np.testing.assert_array_equal(first.features, again.features)
    import dataclasses
    explicit = dataclasses.replace(mesh_, levels=config.levels)
    np.testing.assert_array_equal(ExampleSource([explicit], config).build(5).features, first.features)


def test_a_level_without_noise_model_or_stored_noise_is_refused_by_name():
    import dataclasses
    mesh_ = dataclasses.replace(_box_mesh(), levels=("scan",))
    with pytest.raises(ValueError, match="box: level 'scan' has no noise model"):
        ExampleSource([mesh_], TrainConfig(patch_faces=100_000)).build(0)


def test_clean_examples_strong_noise_and_impulsive_noise_enter_training_only(small):
    base = tiny_train_config(levels=("n1",))
    clean = ExampleSource([small], base.replace(clean_fraction=1.0)).build(0)
    assert clean.source == "clean" and clean.level == "clean"
    # The input normals are the clean ones: the targets, row for row.
    np.testing.assert_allclose(clean.features[clean.valid, :3], clean.targets[clean.valid], atol=1e-5)
    noisy = ExampleSource([small], base).build(0)
    assert noisy.source == "fresh" and np.abs(noisy.features[:, :3] - noisy.targets).max() > 1e-2

    strong = base.replace(train_strengths=(0.6,))
    levels = {ExampleSource([small], strong).build(k).level for k in range(12)}
    assert levels == {"n1", "0.6"}
    impulsive = ExampleSource([small], base.replace(impulsive_fraction=1.0)).build(0)
    assert impulsive.source == "impulsive"
    moved = np.linalg.norm(impulsive.features[impulsive.valid, :3] - impulsive.targets[impulsive.valid], axis=1) > 1e-4
    assert 0 < moved.mean() < 0.8  # a tenth of the vertices moved: most faces keep their normal
    for config in (base.replace(clean_fraction=1.0), strong, base.replace(impulsive_fraction=1.0)):
        for a, b in zip(validation_examples([small], base), validation_examples([small], config)):
            np.testing.assert_array_equal(a.features, b.features)


@pytest.mark.parametrize("changes, words", [
    ({"clean_fraction": 1.5}, "clean_fraction must be a share in"), ({"impulsive_fraction": -0.1}, "impulsive"),
    ({"train_strengths": (0.3, 0.0)}, r"\(0, 2\] mean edge lengths, got 0.0"),
    ({"coarse_fraction": 2.0}, "coarse_fraction must be a share in"), ({"coarse_ratio": 1.0}, r"coarse_ratio .* \(0, 1\), got 1.0"),
])
def test_bad_shares_and_strengths_are_refused_by_value(changes, words):
    with pytest.raises(ValueError, match=words):
        tiny_train_config(**changes)
