"""Training: loss, rotation, a step that learns, exact resume, serialisation, the experiment end to end."""

import io
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import trimesh

from jaxdenoise import noise, train, unet

# Small enough to compile in seconds; the tests check the machinery, not the quality.
TINY = unet.UNetConfig(m=4, widths=(8, 16, 16), head_width=32)


def _tiny_config(**changes):
    base = train.TrainConfig(steps=4, learning_rate=1e-2, patch_faces=1280, sampled_faces=128, pool_size=2,
                             validation_every=0, log_every=100, network=TINY)
    return base.replace(**changes)


@pytest.fixture(scope="module")
def ico():
    return train.training_mesh("ico", trimesh.creation.icosphere(3))  # 1280 faces


def test_angle_degrees_accurate_and_finite_gradient():
    a = jnp.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    b = jnp.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]])
    np.testing.assert_allclose(train.angle_degrees(a, b), [0.0, 90.0, 180.0], atol=1e-3)
    grad = jax.grad(lambda x: train.angle_degrees(x, b).sum())(a)
    assert np.isfinite(np.asarray(grad)).all()


def test_random_rotation_is_a_rotation_and_rotation_commutes_with_the_loss():
    rng = np.random.default_rng(0)
    r = train.random_rotation(rng)
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0)
    features = rng.normal(size=(5, 6)).astype(np.float32)
    rotated = np.asarray(train.rotate_features(jnp.asarray(features), jnp.asarray(r, jnp.float32)))
    np.testing.assert_allclose(rotated[:, :3], features[:, :3] @ r.T, atol=1e-5)
    np.testing.assert_allclose(rotated[:, 3:], features[:, 3:] @ r.T, atol=1e-5)


def test_sample_rows_distinct_or_padded():
    rows, weights = train.sample_rows(np.arange(10, dtype=np.int32), 4, np.random.default_rng(0))
    assert len(set(rows.tolist())) == 4 and weights.sum() == 4
    rows, weights = train.sample_rows(np.arange(3, dtype=np.int32), 5, np.random.default_rng(0))
    assert rows.tolist()[:3] == [0, 1, 2] and weights.tolist() == [1, 1, 1, 0, 0]


def test_example_targets_are_clean_normals_and_padding_is_zero(ico):
    offset = noise.displacements(ico.vertices, ico.faces, 0.3, rng=0)
    example = train.make_example(ico.vertices + offset, ico.vertices, ico.faces)
    n = example.n_faces
    assert n == 1280 and example.valid.size == n
    np.testing.assert_allclose(np.linalg.norm(example.targets[:n], axis=1), 1.0, atol=1e-5)
    assert not example.targets[n:].any() and not example.features[n:].any()
    # The noise moved the input normals away from the targets.
    assert np.mean(np.sum(example.features[:n, :3] * example.targets[:n], axis=1)) < 0.999


def test_train_step_lowers_the_loss_on_a_tiny_mesh(ico):
    config = _tiny_config()
    offset = noise.displacements(ico.vertices, ico.faces, 0.2, rng=1)
    example = train.make_example(ico.vertices + offset, ico.vertices, ico.faces)
    state = train.init_state(config)
    step = train.train_step_for(config)
    rows, weights = train.sample_rows(example.valid, 256, np.random.default_rng(0))
    args = (jnp.asarray(example.features), example.hierarchy, jnp.eye(3), jnp.asarray(rows),
            jnp.asarray(example.targets[rows]), jnp.asarray(weights))
    params, opt_state = state.params, state.opt_state
    losses = []
    for _ in range(15):
        params, opt_state, loss = step(params, opt_state, *args)
        losses.append(float(loss))
    assert np.isfinite(losses).all()
    assert losses[-1] < losses[0] - 5.0, losses


def test_checkpoint_resume_matches_an_uninterrupted_run(ico, tmp_path):
    config = _tiny_config(steps=4)
    whole = train.train(config, [ico], workdir=tmp_path / "whole", stream=io.StringIO())
    first = train.train(config.replace(steps=2), [ico], workdir=tmp_path / "split", stream=io.StringIO())
    assert first.state.step == 2
    log = io.StringIO()
    resumed = train.train(config, [ico], workdir=tmp_path / "split", stream=log)
    assert "resuming" in log.getvalue() and resumed.state.step == 4
    for a, b in zip(jax.tree_util.tree_leaves(whole.params), jax.tree_util.tree_leaves(resumed.params)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert [h["loss"] for h in whole.history] == [h["loss"] for h in resumed.history]
    # A checkpoint refuses a run whose configuration differs in what shapes the result.
    with pytest.raises(ValueError, match="different configuration"):
        train.train(config.replace(learning_rate=1e-3), [ico], workdir=tmp_path / "split", stream=io.StringIO())


def test_params_round_trip_through_msgpack(tmp_path):
    params = unet.init_params(jax.random.key(1), TINY)
    path = train.save_params(tmp_path / "p.msgpack", params)
    assert not path.read_bytes().startswith(b"\x80")  # not a pickle
    loaded = train.load_params(path)
    assert jax.tree_util.tree_structure(loaded) == jax.tree_util.tree_structure(params)
    for a, b in zip(jax.tree_util.tree_leaves(params), jax.tree_util.tree_leaves(loaded)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_experiment_runs_end_to_end_on_the_test_config(tmp_path):
    from experiments import synthetic
    from experiments.configs import get_config

    # No held-back mesh: one forward program fewer to compile (validation is not tested here).
    config = get_config("test").replace(validation_meshes=0).replace_train(steps=2)
    out = synthetic.train_and_evaluate(config, tmp_path)
    for key in ("json", "markdown", "plot"):
        assert out["paths"][key].is_file()
    report = json.loads(out["paths"]["json"].read_text())
    methods = {r["method"] for r in report["rows"]}
    assert {"noisy", "laplacian", "network (raw normals)", "network + vertex update",
            "network + vertex update + refinement"} <= methods
    assert set(report["summary"]["by_category"]) and set(report["summary"]["by_level"]) == {"n2"}
    assert (tmp_path / "checkpoint.msgpack").is_file() and (tmp_path / "model.msgpack").is_file()
    assert out["paths"]["plot"].read_text().startswith("<svg")


def test_init_from_starts_a_new_run_from_a_checkpoint_and_checks_shapes(ico, tmp_path):
    config = _tiny_config(steps=2)
    first = train.train(config, [ico], workdir=tmp_path / "first", stream=io.StringIO())
    log = io.StringIO()
    tuned = train.train(config.replace(steps=0, init_from=str(tmp_path / "first" / "checkpoint.msgpack")), [ico],
                        workdir=tmp_path / "second", stream=log)
    assert "starting from the parameters" in log.getvalue()
    for a, b in zip(jax.tree_util.tree_leaves(first.params), jax.tree_util.tree_leaves(tuned.params)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    wider = config.replace(network=TINY.replace(head_width=48), init_from=str(tmp_path / "first" / "checkpoint.msgpack"))
    with pytest.raises(ValueError, match="shape"):
        train.train(wider, [ico], workdir=tmp_path / "third", stream=io.StringIO())


def test_a_checkpoint_without_a_newer_nested_option_resumes_with_its_default(ico, tmp_path):
    from flax import serialization

    config = _tiny_config(steps=2)
    train.train(config, [ico], workdir=tmp_path, stream=io.StringIO())
    path = tmp_path / "checkpoint.msgpack"
    payload = serialization.msgpack_restore(path.read_bytes())
    saved = json.loads(payload["config"])
    del saved["network"]["frame"], saved["init_from"]  # as written before these options existed
    payload["config"] = json.dumps(saved)
    path.write_bytes(serialization.msgpack_serialize(payload))
    resumed = train.train(config.replace(steps=3), [ico], workdir=tmp_path, stream=io.StringIO())
    assert resumed.state.step == 3
    with pytest.raises(ValueError, match="network"):
        train.train(config.replace(steps=4, network=TINY.replace(frame="principal_axes")), [ico], workdir=tmp_path,
                    stream=io.StringIO())


def test_cosine_schedule_decays_to_its_floor_and_counts_in_the_optimiser_state():
    config = _tiny_config(steps=4, schedule="cosine", final_learning_rate_fraction=0.1)
    optimizer = train.make_optimizer(config)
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
    with pytest.raises(ValueError, match="schedule must be"):
        _tiny_config(schedule="linear")


def test_init_from_a_network_whose_head_did_not_see_the_normal_starts_at_its_output(ico, tmp_path):
    config = _tiny_config(steps=2)
    first = train.train(config, [ico], workdir=tmp_path / "first", stream=io.StringIO())
    seeing = TINY.replace(head_sees_normal=True)
    params = train.initial_params(tmp_path / "first" / "checkpoint.msgpack", unet.init_params(jax.random.key(1), seeing))
    assert params["head0"]["hidden"]["w"].shape == (TINY.widths[0] + 3, TINY.head_width)
    assert float(jnp.abs(params["head0"]["hidden"]["w"][TINY.widths[0]:]).max()) == 0.0
    example = train.make_example(ico.vertices + 0.01, ico.vertices, ico.faces)
    features = jnp.asarray(example.features)
    np.testing.assert_allclose(np.asarray(unet.apply(params, features, example.hierarchy, seeing)),
                               np.asarray(unet.apply(first.params, features, example.hierarchy, TINY)), atol=1e-6)
    # The new rows receive gradient, so training can use the face's own normal.
    rows = jnp.asarray(example.valid[:64])

    def loss(p):
        return jnp.mean(train.angle_degrees(unet.apply(p, features, example.hierarchy, seeing, rows),
                                            jnp.asarray(example.targets)[rows]))

    grads = jax.grad(loss)(params)
    assert float(jnp.abs(grads["head0"]["hidden"]["w"][TINY.widths[0]:]).max()) > 0.0


def _subdivided_box():
    box = trimesh.creation.box()
    for _ in range(3):
        box = box.subdivide()
    return box  # 768 faces: flat sides with 90-degree edges


def test_crease_angles_are_90_degrees_along_the_edges_of_a_box_and_0_inside_its_sides():
    box = _subdivided_box()
    example = train.make_example(box.vertices, box.vertices, box.faces)
    crease = example.crease[example.valid]
    # A face touches an edge of the box when one of its vertices lies on two sides at once.
    on_sides = np.sum(np.isclose(np.abs(box.vertices), 0.5), axis=1)
    touching = (on_sides[box.faces] >= 2).any(axis=1)
    assert np.all(np.isin(np.round(crease, 3), [0.0, 90.0]))
    assert np.sum(crease > 45) == np.sum(touching)
    assert np.all(example.crease[example.n_faces:] == 0.0)


def test_sharp_fraction_draws_that_share_of_the_loss_rows_among_sharp_faces():
    box = _subdivided_box()
    example = train.make_example(box.vertices, box.vertices, box.faces)
    sharp = set(example.valid[example.crease[example.valid] > 20].tolist())
    assert 0 < len(sharp) < example.n_faces / 2
    config = train.TrainConfig(sampled_faces=200, sharp_fraction=0.5)
    rows, weights = train.sample_loss_rows(example, config, np.random.default_rng(0))
    assert rows.shape == weights.shape == (200,) and np.all(weights == 1.0)
    assert np.mean([r in sharp for r in rows]) >= 0.5
    uniform_rows, _ = train.sample_loss_rows(example, config.replace(sharp_fraction=0.0), np.random.default_rng(0))
    expected, _ = train.sample_rows(example.valid, 200, np.random.default_rng(0))
    np.testing.assert_array_equal(uniform_rows, expected)
    assert np.mean([r in sharp for r in uniform_rows]) < 0.5
    with pytest.raises(ValueError, match="sharp_fraction"):
        train.TrainConfig(sharp_fraction=1.5)
    with pytest.raises(ValueError, match="sharp_angle"):
        train.TrainConfig(sharp_angle=-5.0)


def test_accumulated_steps_update_every_k_examples_with_the_mean_gradient_and_resume_exactly(ico, tmp_path):
    with pytest.raises(ValueError, match="accumulate"):
        train.TrainConfig(accumulate=0)
    config = _tiny_config(steps=4, accumulate=2)
    whole = train.train(config, [ico], workdir=tmp_path / "whole", stream=io.StringIO())
    after_one = train.train(config.replace(steps=1), [ico], stream=io.StringIO())
    start = train.init_state(config).params
    # After one example nothing has moved; the update comes with the second.
    for a, b in zip(jax.tree_util.tree_leaves(start), jax.tree_util.tree_leaves(after_one.params)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    after_two = train.train(config.replace(steps=2), [ico], stream=io.StringIO())
    assert any(not np.array_equal(np.asarray(a), np.asarray(b)) for a, b in
               zip(jax.tree_util.tree_leaves(start), jax.tree_util.tree_leaves(after_two.params)))
    # That update is Adam's first step on the mean of the two examples' gradients: a step of
    # about the learning rate on every weight, whose sign is that of the mean gradient.
    source = train.ExampleSource([ico], config)
    pool = train.ExamplePool(source, config)
    state = train.init_state(config)
    rng = state.rng
    grads = []
    for step in range(2):
        pool.advance(step)
        example = pool.slots[int(rng.integers(config.pool_size))]
        args = train.step_arguments(example, config, rng)
        grads.append(jax.grad(train.loss_fn)(start, *args, config.network))
    mean = jax.tree_util.tree_map(lambda a, b: (a + b) / 2, *grads)
    moved = jax.tree_util.tree_map(lambda a, b: b - a, start, after_two.params)
    w_mean, w_moved = np.asarray(mean["down0"]["W"]).ravel(), np.asarray(moved["down0"]["W"]).ravel()
    strong = np.abs(w_mean) > 1e-3 * np.abs(w_mean).max()
    assert (np.sign(w_moved[strong]) == -np.sign(w_mean[strong])).mean() > 0.99
    # Split in the middle of an accumulation, the run resumes to the same parameters.
    train.train(config.replace(steps=3), [ico], workdir=tmp_path / "split", stream=io.StringIO())
    resumed = train.train(config, [ico], workdir=tmp_path / "split", stream=io.StringIO())
    for a, b in zip(jax.tree_util.tree_leaves(whole.params), jax.tree_util.tree_leaves(resumed.params)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_example_seed_draws_new_examples_but_keeps_the_validation_draws(ico):
    with pytest.raises(ValueError, match="example_seed must be a non-negative integer, got -1"):
        _tiny_config(example_seed=-1)
    base = _tiny_config(seed=3)
    features = lambda config, k: train.ExampleSource([ico], config).build(k).features
    # Unset, or equal to the seed, it changes nothing; another value gives other noise.
    np.testing.assert_array_equal(features(base, 0), features(base.replace(example_seed=3), 0))
    assert not np.allclose(features(base, 0), features(base.replace(example_seed=4), 0))
    # The step's random state (rotations, loss faces) follows it too, the initial parameters do not.
    assert train.init_state(base).rng.integers(2**31) != train.init_state(base.replace(example_seed=4)).rng.integers(2**31)
    for a, b in zip(jax.tree_util.tree_leaves(train.init_state(base).params),
                    jax.tree_util.tree_leaves(train.init_state(base.replace(example_seed=4)).params)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    # Validation examples depend on ``seed`` alone, so a later stage's validations compare.
    for a, b in zip(train.validation_examples([ico], base), train.validation_examples([ico], base.replace(example_seed=4))):
        np.testing.assert_array_equal(a.features, b.features)


def test_another_noise_kind_draws_fresh_noise_of_that_kind_even_where_a_real_file_exists():
    from experiments import evaluation

    sphere = trimesh.creation.icosphere(3)
    real = trimesh.Trimesh(sphere.vertices * 1.01, sphere.faces, process=False)
    m = train.training_mesh("ico", sphere, {"n2": real})
    with pytest.raises(ValueError, match="unknown noise_kind 'pink'"):
        _tiny_config(noise_kind="pink")
    config = _tiny_config(levels=("n2",), real_noisy_fraction=1.0)
    assert train.ExampleSource([m], config).build(0).source == "real"
    assert train.ExampleSource([m], config.replace(noise_kind="smooth")).build(0).source == "fresh"
    # The same rule for test cases: the real file only for CNR's own model.
    (normal,) = evaluation.cases_from_meshes([m], ["n2"])
    (smooth,) = evaluation.cases_from_meshes([m], ["n2"], kind="smooth")
    assert normal.source == "real" and smooth.source == "fresh"
    offset = smooth.noisy.vertices - sphere.vertices
    along = np.einsum("ij,ij->i", offset, noise.vertex_normals(np.asarray(sphere.vertices), np.asarray(sphere.faces)))
    edges = np.asarray(sphere.edges_unique)
    assert np.corrcoef(along[edges[:, 0]], along[edges[:, 1]])[0, 1] > 0.8  # neighbours move together


def test_split_validation_splits_names_as_it_splits_the_meshes_of_those_names():
    names = [f"mesh{i:02d}" for i in range(12)]
    meshes = [train.TrainingMesh(n, np.zeros((3, 3)), np.array([[0, 1, 2]])) for n in names]
    fit, held = train.split_validation(meshes, 3, seed=5)
    fit_names, held_names = train.split_validation(names, 3, seed=5)
    assert [m.name for m in fit] == fit_names and [m.name for m in held] == held_names
    assert len(held_names) == 3 and sorted(fit_names + held_names) == names
