"""``jaxdenoise.training.cascade``: a cascade's first stage, and the examples of a second stage."""

import io
import warnings

import jax
import numpy as np
import pytest
import trimesh

from jaxdenoise import noise, patches, pipeline, unet, weights
from jaxdenoise.options import DenoiseOptions
from jaxdenoise.training import cascade
from jaxdenoise.training.config import TrainConfig
from jaxdenoise.training.examples import (ExampleSource, make_example, training_mesh, validation_draws,
                                          validation_examples)
from jaxdenoise.training.loop import train
from tests.helpers import TINY, identity_head, tiny_train_config

FRAMED = TINY.replace(frame="principal_axes", head_sees_normal=True)


@pytest.fixture(scope="module")
def ico():
    return training_mesh("ico", trimesh.creation.icosphere(3))  # 1280 faces


@pytest.fixture(scope="module")
def noisy(ico):
    return ico.vertices + noise.displacements(ico.vertices, ico.faces, 0.3, rng=0)


@pytest.fixture(scope="module")
def random_stage():
    return unet.init_params(jax.random.key(3), FRAMED), FRAMED


@pytest.fixture(scope="module")
def stage_file(tmp_path_factory, random_stage):
    path = tmp_path_factory.mktemp("stage") / "first.msgpack"
    weights.save_model(path, *random_stage)
    return str(path)


def test_a_first_stage_that_returns_the_input_normals_leaves_the_mesh_where_it_is(ico, noisy):
    # Every vertex already lies on its faces' planes, so the vertex update has nothing to do.
    stage = (identity_head(unet.init_params(jax.random.key(0), FRAMED), FRAMED), FRAMED)
    out = cascade.first_stage(noisy, ico.faces, None, stage)
    scale = np.ptp(noisy, axis=0).max()
    np.testing.assert_allclose(out, noisy, atol=1e-5 * scale)


def test_the_first_stage_is_denoise_without_refinement_or_noise_bound(ico, noisy, random_stage):
    out = cascade.first_stage(noisy, ico.faces, None, random_stage)
    options = DenoiseOptions(refinement="none", noise_bound=None)
    expected = pipeline.denoise(trimesh.Trimesh(noisy, ico.faces, process=False), *random_stage, options)
    np.testing.assert_allclose(out, expected.vertices, atol=1e-9)
    assert np.abs(out - noisy).max() > 1e-4  # a random network does move the vertices


def test_on_a_patch_only_its_vertices_move_as_on_the_patch_alone(ico, noisy, random_stage):
    face_ids = np.arange(600)
    out = cascade.first_stage(noisy, ico.faces, face_ids, random_stage)
    sub_vertices, sub_faces, vertex_ids = patches.submesh(noisy, ico.faces, face_ids)
    others = np.setdiff1d(np.arange(len(noisy)), vertex_ids)
    np.testing.assert_array_equal(out[others], noisy[others])
    np.testing.assert_allclose(out[vertex_ids], cascade.first_stage(sub_vertices, sub_faces, None, random_stage),
                               atol=1e-12)
    assert not np.shares_memory(out, noisy)


def test_a_second_stage_s_examples_are_built_from_the_first_stage_s_output(ico, stage_file, random_stage):
    config = tiny_train_config(cascade_from=stage_file)
    source, plain = ExampleSource([ico], config), ExampleSource([ico], config.replace(cascade_from=None))
    cascaded, reference = source.build(0), plain.build(0)
    # The same draw (mesh, noise, patch) and targets (rows in the Morton order of other positions);
    # the inputs are what the first stage made of it.
    def rows(a):
        return a[np.lexsort(a.T[::-1])]

    np.testing.assert_array_equal(rows(cascaded.targets), rows(reference.targets))
    assert (cascaded.name, cascaded.level, cascaded.source) == (reference.name, reference.level, reference.source)
    assert np.abs(rows(cascaded.features[:, :3]) - rows(reference.features[:, :3])).max() > 1e-3
    # Validation too, from the same draws as without a cascade.
    validation = tiny_train_config(cascade_from=stage_file, validation_patch_faces=1280)
    for example, (m, level, noisy, face_ids, source_kind) in zip(validation_examples([ico], validation),
                                                                 validation_draws([ico], validation)):
        expected = make_example(cascade.first_stage(noisy, m.faces, face_ids, random_stage), m.vertices, m.faces,
                                face_ids, validation.graph_kind, 0, m.name, level, source_kind)
        np.testing.assert_allclose(example.features, expected.features, atol=1e-6)


def test_a_cascade_trains_and_validates(ico, stage_file, tmp_path):
    config = tiny_train_config(cascade_from=stage_file, steps=2, validation_every=2, validation_patch_faces=1280)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        result = train(config, [ico], [ico], tmp_path, stream=io.StringIO())
    assert result.state.step == 2 and np.isfinite(result.history[-1]["validation"])


def test_a_cascade_names_a_usable_first_stage(ico, tmp_path):
    with pytest.raises(ValueError, match="cascade_from must name a model file"):
        TrainConfig(cascade_from="")
    with pytest.raises(ValueError, match="angle loss only"):
        TrainConfig(cascade_from="first.msgpack", loss="chamfer")
    missing = str(tmp_path / "absent.msgpack")
    with pytest.raises(ValueError, match=f"no model file at {missing}"):
        train(tiny_train_config(cascade_from=missing), [ico])
    multi = tmp_path / "multi.msgpack"
    network = TINY.replace(multi_scale=True)
    weights.save_model(multi, unet.init_params(jax.random.key(0), network), network)
    with pytest.raises(ValueError, match="multi-scale"):
        train(tiny_train_config(cascade_from=str(multi)), [ico])


def test_validation_examples_run_a_chain_of_stages_in_turn(ico, stage_file, random_stage):
    # A chain given replaces cascade_from: the draws go through each stage in turn, an empty
    # chain leaves them as they were drawn.
    config = tiny_train_config(cascade_from=stage_file, validation_patch_faces=1280)
    chained = validation_examples([ico], config, [random_stage, random_stage])
    plain = validation_examples([ico], config, [])
    assert len(chained) == len(plain) == len(config.levels)
    for twice, drawn, (m, level, noisy, face_ids, source_kind) in zip(chained, plain, validation_draws([ico], config)):
        once = cascade.first_stage(noisy, m.faces, face_ids, random_stage)
        expected = make_example(cascade.first_stage(once, m.faces, face_ids, random_stage), m.vertices, m.faces,
                                face_ids, config.graph_kind, 0, m.name, level, source_kind)
        np.testing.assert_allclose(twice.features, expected.features, atol=1e-6)
        untouched = make_example(noisy, m.vertices, m.faces, face_ids, config.graph_kind, 0, m.name, level, source_kind)
        np.testing.assert_allclose(drawn.features, untouched.features, atol=1e-6)
        assert np.abs(twice.features[:, :3] - drawn.features[:, :3]).max() > 1e-3


def test_the_benchmarks_first_stage_is_the_training_one_in_the_prepared_frame(ico, noisy, random_stage):
    from benchmarks.quality_bars import after_first_stage
    from jaxdenoise import mesh

    prepared = mesh.prepare(trimesh.Trimesh(noisy, ico.faces, process=False))
    before = prepared.vertices.copy()
    seen = after_first_stage(prepared, random_stage, DenoiseOptions())
    np.testing.assert_array_equal(prepared.vertices, before)  # a new mesh, the input untouched
    np.testing.assert_array_equal(seen.faces, prepared.faces)
    back = prepared.to_trimesh(seen.vertices, ico.faces).vertices  # the caller's frame
    np.testing.assert_allclose(back, cascade.first_stage(noisy, ico.faces, None, random_stage), atol=1e-9)
