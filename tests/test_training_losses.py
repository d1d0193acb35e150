"""``jaxdenoise.training.losses``: the angle, rotations, sampled rows, the optimiser and a step that learns."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import trimesh

from jaxdenoise import noise, unet
from jaxdenoise.training import losses
from jaxdenoise.training.config import TrainConfig
from jaxdenoise.training.examples import make_example
from tests.helpers import TINY, fixed_objective_losses, identity_head, tiny_train_config


@pytest.fixture(scope="module")
def ico_example():
    ico = trimesh.creation.icosphere(3)  # 1280 faces
    vertices, faces = np.asarray(ico.vertices), np.asarray(ico.faces)
    return make_example(vertices + noise.displacements(vertices, faces, 0.2, rng=1), vertices, faces)


def test_angle_degrees_accurate_and_finite_gradient():
    a = jnp.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.6, 0.8]])
    b = jnp.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(losses.angle_degrees(a, b), [0.0, 90.0, 180.0, np.degrees(np.arccos(0.8))], atol=1e-3)
    grad = jax.grad(lambda x: losses.angle_degrees(x, b).sum())(a)
    assert np.isfinite(np.asarray(grad)).all()


def test_random_rotation_is_a_rotation_and_rotates_both_halves_of_the_features():
    rng = np.random.default_rng(0)
    r = losses.random_rotation(rng)
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0)
    assert not np.allclose(r, losses.random_rotation(rng))
    features = rng.normal(size=(5, 6)).astype(np.float32)
    rotated = np.asarray(losses.rotate_features(jnp.asarray(features), jnp.asarray(r, jnp.float32)))
    np.testing.assert_allclose(rotated[:, :3], features[:, :3] @ r.T, atol=1e-5)
    np.testing.assert_allclose(rotated[:, 3:], features[:, 3:] @ r.T, atol=1e-5)


def test_sample_rows_distinct_or_padded():
    rows, weights = losses.sample_rows(np.arange(10, dtype=np.int32), 4, np.random.default_rng(0))
    assert len(set(rows.tolist())) == 4 and weights.sum() == 4 and rows.dtype == np.int32
    rows, weights = losses.sample_rows(np.arange(3, dtype=np.int32), 5, np.random.default_rng(0))
    assert rows.tolist()[:3] == [0, 1, 2] and weights.tolist() == [1, 1, 1, 0, 0]


def test_sharp_fraction_draws_that_share_of_the_loss_rows_among_sharp_faces():
    box = trimesh.creation.box()
    for _ in range(3):
        box = box.subdivide()  # 768 faces: flat sides with 90-degree edges
    example = make_example(box.vertices, box.vertices, box.faces)
    sharp = set(example.valid[example.crease[example.valid] > 20].tolist())
    assert 0 < len(sharp) < example.n_faces / 2
    config = TrainConfig(sampled_faces=200, sharp_fraction=0.5)
    rows, weights = losses.sample_loss_rows(example, config, np.random.default_rng(0))
    assert rows.shape == weights.shape == (200,) and np.all(weights == 1.0)
    assert np.mean([r in sharp for r in rows]) >= 0.5
    uniform_rows, _ = losses.sample_loss_rows(example, config.replace(sharp_fraction=0.0), np.random.default_rng(0))
    expected, _ = losses.sample_rows(example.valid, 200, np.random.default_rng(0))
    np.testing.assert_array_equal(uniform_rows, expected)
    assert np.mean([r in sharp for r in uniform_rows]) < 0.5


# In the principal-axis frame, with a head that also sees the input normal (so that
# identity_head can make its output known).
FRAMED = TINY.replace(frame="principal_axes", head_sees_normal=True)
# Jitted once for the tests below (eager runs of the network compile every operation apart).
loss_jit = jax.jit(losses.loss_fn, static_argnames=("network", "sign_flips"))


def test_the_loss_is_the_weighted_mean_angle_and_the_same_for_any_rotation_in_the_frame(ico_example):
    example = ico_example
    params = unet.init_params(jax.random.key(1), FRAMED)
    rows = jnp.arange(200, dtype=jnp.int32)
    features, targets = jnp.asarray(example.features), jnp.asarray(example.targets[:200])
    predicted = losses.predict_padded(params, features, example.hierarchy, FRAMED)[:200]
    weights = jnp.asarray(np.r_[np.ones(150), np.zeros(50)], jnp.float32)  # filler rows count for nothing
    expected = float(jnp.mean(losses.angle_degrees(predicted, targets)[:150]))
    loss = float(loss_jit(params, features, example.hierarchy, jnp.eye(3), rows, targets, weights, FRAMED))
    assert loss == pytest.approx(expected, rel=1e-4)
    rotation = jnp.asarray(losses.random_rotation(np.random.default_rng(3)), jnp.float32)
    turned = float(loss_jit(params, features, example.hierarchy, rotation, rows, targets, weights, FRAMED))
    assert turned == pytest.approx(loss, abs=5e-3)


def test_training_with_sign_flips_sees_the_frame_in_the_sign_choice_its_rotation_draws(ico_example):
    # A network in the principal-axis frame gives the same loss for any rotation of the example;
    # with sign flips, two rotations whose diagonals differ in sign give different frames, so
    # (for an untrained network) different losses, and the same flip gives the same loss.
    example = ico_example
    params = unet.init_params(jax.random.key(1), FRAMED)
    rows = jnp.arange(200, dtype=jnp.int32)
    args = (jnp.asarray(example.features), example.hierarchy)
    tail = (rows, jnp.asarray(example.targets[:200]), jnp.ones(200, jnp.float32), FRAMED)
    rotation = jnp.asarray(losses.random_rotation(np.random.default_rng(3)), jnp.float32)
    flipped = jnp.asarray(np.diag([-1.0, -1.0, 1.0]), jnp.float32) @ rotation  # other signs of R00, R11
    plain = [float(loss_jit(params, *args, r, *tail)) for r in (rotation, flipped)]
    assert plain[0] == pytest.approx(plain[1], abs=5e-3)
    with_flips = [float(loss_jit(params, *args, r, *tail, sign_flips=True)) for r in (rotation, flipped)]
    assert abs(with_flips[0] - with_flips[1]) > 0.1, with_flips
    same_flip = jnp.asarray(losses.random_rotation(np.random.default_rng(11)), jnp.float32)
    same_flip = jnp.asarray(np.diag(np.sign(np.diag(np.asarray(same_flip))) * np.sign(np.diag(np.asarray(rotation)))),
                            jnp.float32) @ same_flip  # row signs set so its diagonal signs match rotation's
    assert float(loss_jit(params, *args, same_flip, *tail, sign_flips=True)) == pytest.approx(with_flips[0], abs=5e-3)


def test_train_step_lowers_the_loss_on_a_tiny_mesh(ico_example):
    config = tiny_train_config()
    # The same rotation and loss faces every step: a fixed objective, which a working step lowers.
    step_losses = fixed_objective_losses(config, ico_example, 15)
    assert np.isfinite(step_losses).all()
    assert step_losses[-1] < step_losses[0] - 5.0, step_losses
    # Runs with the same optimiser and network share one compiled step.
    assert losses.train_step_for(config.replace(steps=9)) is losses.train_step_for(config)
    assert losses.train_step_for(config.replace(learning_rate=1e-3)) is not losses.train_step_for(config)


def test_step_arguments_draw_a_rotation_and_the_loss_rows_from_the_generator(ico_example):
    config = tiny_train_config()
    a = losses.step_arguments(ico_example, config, np.random.default_rng(5))
    b = losses.step_arguments(ico_example, config, np.random.default_rng(5))
    c = losses.step_arguments(ico_example, config, np.random.default_rng(6))
    features, _, rotation, rows, targets, weights = a
    np.testing.assert_array_equal(np.asarray(features), ico_example.features)
    assert rows.shape == (config.sampled_faces,) and np.all(np.asarray(weights) == 1.0)
    np.testing.assert_array_equal(np.asarray(targets), ico_example.targets[np.asarray(rows)])
    np.testing.assert_allclose(np.asarray(rotation) @ np.asarray(rotation).T, np.eye(3), atol=1e-6)
    np.testing.assert_array_equal(np.asarray(rotation), np.asarray(b[2]))
    assert not np.allclose(np.asarray(rotation), np.asarray(c[2]))


def test_example_error_is_the_mean_angle_over_the_valid_rows(ico_example):
    # A network that returns its input normals: its error is the noise's, counted in numpy.
    params = identity_head(unet.init_params(jax.random.key(1), FRAMED), FRAMED)
    rows = ico_example.valid
    cosine = np.clip(np.sum(ico_example.features[rows, :3] * ico_example.targets[rows], axis=1), -1.0, 1.0)
    expected = np.degrees(np.arccos(cosine)).mean()
    assert 1.0 < expected < 30.0
    assert losses.example_error(params, ico_example, FRAMED) == pytest.approx(expected, rel=1e-3)
    assert losses.loss_unit(tiny_train_config()) == ("deg", 1.0)
    assert losses.loss_unit(tiny_train_config(loss="chamfer")) == ("e-3 diag", 1e3)


def test_cosine_schedule_decays_to_its_floor_and_counts_in_the_optimiser_state():
    config = tiny_train_config(steps=4, schedule="cosine", final_learning_rate_fraction=0.1)
    optimizer = losses.make_optimizer(config)
    params = {"w": jnp.zeros(3)}
    state = optimizer.init(params)
    sizes = []
    for _ in range(5):
        updates, state = optimizer.update({"w": jnp.ones(3)}, state, params)
        sizes.append(float(jnp.abs(updates["w"][0])))
    # Adam's first steps have unit-size normalised updates: the size is the learning rate.
    np.testing.assert_allclose(sizes[0], config.learning_rate, rtol=1e-3)
    np.testing.assert_allclose(sizes[-1], 0.1 * config.learning_rate, rtol=1e-3)
    # The schedule's step count is part of the optimiser state that checkpoints keep.
    counts = [leaf for leaf in jax.tree_util.tree_leaves(state) if np.ndim(leaf) == 0]
    assert counts and all(int(c) == 5 for c in counts)
    # A constant schedule keeps its size.
    constant = losses.make_optimizer(config.replace(schedule="constant"))
    state = constant.init(params)
    for _ in range(5):
        updates, state = constant.update({"w": jnp.ones(3)}, state, params)
    np.testing.assert_allclose(float(jnp.abs(updates["w"][0])), config.learning_rate, rtol=1e-3)


def test_accumulated_steps_update_once_every_k_examples_with_the_mean_gradient():
    config = tiny_train_config(accumulate=2)
    optimizer = losses.make_optimizer(config)
    params = {"w": jnp.zeros(3)}
    state = optimizer.init(params)
    first, state = optimizer.update({"w": jnp.array([1.0, -3.0, 0.5])}, state, params)
    assert float(jnp.abs(first["w"]).max()) == 0.0  # nothing moves after the first example
    second, state = optimizer.update({"w": jnp.array([-3.0, 1.0, 0.5])}, state, params)
    # Adam's first step on the mean gradient (-1, -1, 0.5): the learning rate against its sign.
    np.testing.assert_allclose(np.asarray(second["w"]), [1e-2, 1e-2, -1e-2], rtol=1e-3)
    # A schedule spans the updates, not the examples: a cosine over 4 examples in pairs makes 2
    # updates, the second halfway down (0.55 of the rate; halfway over 4 it would be 0.87).
    cosine = losses.make_optimizer(config.replace(steps=4, schedule="cosine", final_learning_rate_fraction=0.1))
    state = cosine.init(params)
    sizes = []
    for _ in range(4):
        update, state = cosine.update({"w": jnp.ones(3)}, state, params)
        sizes.append(float(jnp.abs(update["w"][0])))
    np.testing.assert_allclose(sizes, [0.0, 1e-2, 0.0, 0.55e-2], rtol=1e-3)
