"""Test-time frame averaging (``DenoiseOptions.frame_averaging``): the orientations, the network
in a rotated frame, the average, and the refusals."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import trimesh

from jaxdenoise import cli, pipeline, train, unet, weights

TINY = unet.UNetConfig(m=4, widths=(8, 16, 16), head_width=32)


def _skewed_ellipsoid(noise: float = 0.01):
    """An ellipsoid with distinct axes, skewed along x (so its principal frame is unique), with
    a little noise: ``(noisy vertices, clean vertices, faces)``."""
    mesh = trimesh.creation.icosphere(3)
    vertices = np.asarray(mesh.vertices) * np.array([1.6, 1.0, 0.7])
    vertices = vertices + 0.1 * vertices[:, :1] ** 2
    noisy = vertices + noise * np.random.default_rng(2).normal(size=vertices.shape)
    return noisy, vertices, np.asarray(mesh.faces)


@pytest.fixture(scope="module")
def inputs():
    noisy, _, faces = _skewed_ellipsoid()
    return pipeline.network_inputs(noisy, faces)


def test_random_rotations_start_with_the_identity_are_proper_and_repeat_with_the_seed():
    rotations = pipeline.averaging_rotations("random", 6, seed=3)
    assert rotations.shape == (6, 3, 3) and rotations.dtype == np.float32
    np.testing.assert_array_equal(rotations[0], np.eye(3))
    for r in rotations:
        np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-6)
        assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-6)
    np.testing.assert_array_equal(rotations, pipeline.averaging_rotations("random", 6, seed=3))
    assert not np.allclose(rotations[1:], pipeline.averaging_rotations("random", 6, seed=4)[1:])
    np.testing.assert_array_equal(pipeline.averaging_rotations("random", 1), np.eye(3)[None])
    np.testing.assert_array_equal(pipeline.averaging_rotations("none"), np.eye(3)[None])


def test_sign_choices_are_the_four_right_handed_flips_of_the_axes():
    signs = pipeline.averaging_rotations("signs")
    assert signs.shape == (4, 3, 3)
    np.testing.assert_array_equal(signs[0], np.eye(3))
    diagonals = {tuple(np.diag(r).astype(int)) for r in signs}
    assert diagonals == {(1, 1, 1), (1, -1, -1), (-1, 1, -1), (-1, -1, 1)}
    for r in signs:
        assert np.count_nonzero(r - np.diag(np.diag(r))) == 0 and np.linalg.det(r) == pytest.approx(1.0)
    # A group: the product of any two is in the set, so flipping the frame's signs only
    # reorders the set, which is why the average does not depend on the signs the frame chose.
    for a in signs:
        for b in signs:
            assert tuple(np.diag(a @ b).astype(int)) in diagonals


def test_sign_averaging_does_not_depend_on_the_signs_the_frame_chose(inputs):
    # Flip two of the principal axes by hand (as a different third-moment sign would) by running
    # each sign choice with an extra flip in front: the average over the four is the same.
    config = TINY.replace(frame="principal_axes")
    params = unet.init_params(jax.random.key(7), config)
    features = jnp.asarray(inputs.features)
    hierarchy = pipeline.graph.to_device(inputs.hierarchy)
    n = int(np.asarray(inputs.hierarchy.graphs[0].node_mask).sum())
    signs = pipeline.averaging_rotations("signs")

    def average(extra):
        total = sum(np.asarray(unet.apply(params, features, hierarchy, config, frame_rotation=jnp.asarray(s @ extra)))
                    for s in signs)[:n]
        return total / np.linalg.norm(total, axis=1, keepdims=True)

    np.testing.assert_allclose(average(signs[2]), average(np.eye(3, dtype=np.float32)), atol=5e-4)  # float32 sums
    one_choice = np.asarray(unet.apply(params, features, hierarchy, config, frame_rotation=jnp.asarray(signs[2])))[:n]
    plain = np.asarray(unet.apply(params, features, hierarchy, config))[:n]
    assert np.abs(one_choice - plain).max() > 1e-2  # one pass does depend on it


def test_a_rotated_frame_without_principal_axes_is_the_network_on_rotated_input(inputs):
    # frame="none": running in frame R is rotating the input by R and the output back.
    params = unet.init_params(jax.random.key(0), TINY)
    features = jnp.asarray(inputs.features)
    hierarchy = pipeline.graph.to_device(inputs.hierarchy)
    rotation = jnp.asarray(pipeline.averaging_rotations("random", 2, seed=1)[1])
    in_frame = unet.apply(params, features, hierarchy, TINY, frame_rotation=rotation)
    by_hand = unet.apply(params, train.rotate_features(features, rotation), hierarchy, TINY) @ rotation
    np.testing.assert_allclose(np.asarray(in_frame), np.asarray(by_hand), atol=1e-5)
    # ... and it is a different network output (the untrained network is far from invariant).
    plain = unet.apply(params, features, hierarchy, TINY)
    assert float(jnp.abs(plain - in_frame).max()) > 1e-2
    # The identity changes nothing.
    same = unet.apply(params, features, hierarchy, TINY, frame_rotation=jnp.eye(3))
    np.testing.assert_allclose(np.asarray(same), np.asarray(plain), atol=1e-6)


@pytest.mark.parametrize("frame_kind", ["principal_axes", "none"])
def test_the_average_is_unit_zero_on_padding_and_the_normalised_sum(inputs, frame_kind):
    config = TINY.replace(frame=frame_kind)
    params = unet.init_params(jax.random.key(1), config)
    options = pipeline.DenoiseOptions(frame_averaging="random", frame_rotations=3, seed=5)
    averaged = np.asarray(pipeline._averaged_outputs(params, config, inputs, options))
    n = int(np.asarray(inputs.hierarchy.graphs[0].node_mask).sum())
    assert n < averaged.shape[0]  # the test needs padding rows
    np.testing.assert_allclose(np.linalg.norm(averaged[:n], axis=1), 1.0, atol=1e-5)
    assert np.all(averaged[n:] == 0.0)
    hierarchy = pipeline.graph.to_device(inputs.hierarchy)
    total = sum(np.asarray(unet.apply(params, jnp.asarray(inputs.features), hierarchy, config, frame_rotation=r))
                for r in pipeline.averaging_rotations("random", 3, seed=5))
    np.testing.assert_allclose(averaged[:n], total[:n] / np.linalg.norm(total[:n], axis=1, keepdims=True), atol=1e-5)


def test_the_average_stays_rotation_equivariant_in_the_principal_frame(inputs):
    # The rotations are taken relative to the principal axes, which turn with the mesh: turning
    # the input turns the averaged normals (without the frame it would not: rotation R @ R0 is
    # not R0 @ R).
    config = TINY.replace(frame="principal_axes")
    params = unet.init_params(jax.random.key(2), config)
    turn = train.random_rotation(np.random.default_rng(9)).astype(np.float32)
    turned_inputs = inputs._replace(features=np.asarray(train.rotate_features(jnp.asarray(inputs.features), turn)))
    n = int(np.asarray(inputs.hierarchy.graphs[0].node_mask).sum())
    for options in (pipeline.DenoiseOptions(frame_averaging="signs"),
                    pipeline.DenoiseOptions(frame_averaging="random", frame_rotations=4)):
        plain = np.asarray(pipeline._averaged_outputs(params, config, inputs, options))[:n]
        turned = np.asarray(pipeline._averaged_outputs(params, config, turned_inputs, options))[:n]
        np.testing.assert_allclose(turned, plain @ turn.T, atol=1e-4)


def test_multi_scale_networks_average_every_level(inputs):
    config = TINY.replace(frame="principal_axes", multi_scale=True)
    params = unet.init_params(jax.random.key(3), config)
    once = pipeline._averaged_outputs(params, config, inputs, pipeline.DenoiseOptions())
    averaged = pipeline._averaged_outputs(params, config, inputs, pipeline.DenoiseOptions(frame_averaging="signs"))
    assert len(averaged) == 3
    for level, (a, b, g) in enumerate(zip(averaged, once, inputs.hierarchy.graphs)):
        mask = np.asarray(g.node_mask)
        np.testing.assert_allclose(np.linalg.norm(np.asarray(a)[mask], axis=1), 1.0, atol=1e-5)
        assert np.asarray(a).shape == np.asarray(b).shape, level
        assert np.abs(np.asarray(a)[mask] - np.asarray(b)[mask]).max() > 1e-3, level


def test_denoise_with_sign_averaging_changes_the_result_and_leaves_the_input_alone():
    noisy, clean, faces = _skewed_ellipsoid(noise=0.02)
    config = TINY.replace(frame="principal_axes")
    params = unet.init_params(jax.random.key(4), config)
    mesh_in = trimesh.Trimesh(noisy, faces, process=False)
    before = mesh_in.vertices.copy()
    once = pipeline.denoise(mesh_in, params, config, pipeline.DenoiseOptions(iterations=5))
    averaged = pipeline.denoise(mesh_in, params, config, pipeline.DenoiseOptions(iterations=5, frame_averaging="signs"))
    np.testing.assert_array_equal(mesh_in.vertices, before)
    np.testing.assert_array_equal(averaged.faces, faces)
    assert averaged.vertices.shape == once.vertices.shape
    assert not np.allclose(averaged.vertices, once.vertices)


@pytest.mark.parametrize("bad", [0, -2, 1.5, True, "4"])
def test_bad_rotation_counts_are_refused_by_name(bad):
    with pytest.raises(ValueError, match="frame_rotations must be a whole number >= 1"):
        pipeline.DenoiseOptions(frame_rotations=bad)


@pytest.mark.parametrize("bad", ["sign", "", None, 4])
def test_unknown_frame_averaging_is_refused_by_name(bad):
    with pytest.raises(ValueError, match="frame_averaging must be one of"):
        pipeline.DenoiseOptions(frame_averaging=bad)


def test_per_face_frames_run_once_whatever_the_averaging(inputs):
    config = TINY.replace(frame="local", weight_init="he")
    params = unet.init_params(jax.random.key(5), config)
    once = pipeline._averaged_outputs(params, config, inputs, pipeline.DenoiseOptions(frame_averaging="none"))
    for mode in ("signs", "random"):
        out = pipeline._averaged_outputs(params, config, inputs, pipeline.DenoiseOptions(frame_averaging=mode))
        np.testing.assert_array_equal(np.asarray(out), np.asarray(once))
    with pytest.raises(ValueError, match="frame='local'"):
        unet.apply(params, jnp.asarray(inputs.features), pipeline.graph.to_device(inputs.hierarchy), config,
                   frame_rotation=jnp.eye(3))


def test_command_line_takes_and_checks_the_averaging(tmp_path, capsys):
    config = TINY.replace(frame="principal_axes")
    model = weights.save_model(tmp_path / "m.msgpack", unet.init_params(jax.random.key(6), config), config)
    noisy, _, faces = _skewed_ellipsoid()
    trimesh.Trimesh(noisy, faces, process=False).export(tmp_path / "in.obj")
    base = ["denoise", str(tmp_path / "in.obj"), str(tmp_path / "out.ply"), "--weights", str(model), "--iterations", "3"]
    assert cli.main(base + ["--frame-averaging", "random", "--rotations", "3"]) == 0
    assert trimesh.load(tmp_path / "out.ply", process=False).faces.shape == faces.shape
    assert cli.main(base + ["--rotations", "0"]) == 2
    assert "--rotations must be at least 1, got 0" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli.main(base + ["--frame-averaging", "all"])
    assert "invalid choice: 'all'" in capsys.readouterr().err
