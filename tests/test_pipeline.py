"""The public pipeline: from a trimesh.Trimesh to a new, denoised one."""

import jax
import numpy as np
import pytest
import trimesh

import jaxdenoise
from jaxdenoise import pipeline
from jaxdenoise import mesh as jm

CONFIG = jaxdenoise.UNetConfig()


@pytest.fixture(scope="module")
def params():
    return jaxdenoise.init_params(jax.random.key(0), CONFIG)


def noisy_sphere(subdivisions=3, sigma=0.01, seed=0):
    sphere = trimesh.creation.icosphere(subdivisions)
    rng = np.random.default_rng(seed)
    return trimesh.Trimesh(sphere.vertices + sigma * rng.normal(size=sphere.vertices.shape), sphere.faces, process=False)


def test_returns_a_new_mesh_with_the_same_faces_and_leaves_the_input_alone(params):
    noisy = noisy_sphere()
    vertices, faces = noisy.vertices.copy(), noisy.faces.copy()
    out = jaxdenoise.denoise(noisy, params, CONFIG, jaxdenoise.DenoiseOptions(iterations=5))
    assert out is not noisy
    np.testing.assert_array_equal(out.faces, faces)
    assert out.vertices.shape == vertices.shape and np.isfinite(out.vertices).all()
    assert not np.allclose(out.vertices, vertices)  # it moved something
    np.testing.assert_array_equal(noisy.vertices, vertices)
    np.testing.assert_array_equal(noisy.faces, faces)


def test_without_parameters_or_bundled_weights_it_says_none_are_bundled(monkeypatch):
    monkeypatch.setattr(pipeline.weights, "bundled_model", lambda: None)
    with pytest.raises(ValueError, match="no trained weights are bundled"):
        jaxdenoise.denoise(noisy_sphere(1))


def test_the_shipped_weights_load_and_denoise_lowers_the_error_of_a_noisy_shape():
    from jaxdenoise import metrics, noise, procedural, weights

    bundled = weights.bundled_model()
    if bundled is None:
        pytest.skip("this checkout ships no weights (jaxdenoise/weights/model.msgpack)")
    params, config = bundled
    assert unet_param_count(params) == jaxdenoise.unet.n_params(config)
    _, clean = procedural.procedural_mesh("cad", n_faces=3000, seed=5)
    noisy = noise.add_noise(clean, "n2", seed=5)
    result = jaxdenoise.denoise(noisy)  # the bundled model, by default
    before, after = metrics.mean_angular_error(noisy, clean), metrics.mean_angular_error(result, clean)
    # n2 noise is about 20 degrees; a trained model brings it to a few (an untrained one does not).
    assert after < 0.5 * before, (before, after)


def unet_param_count(params) -> int:
    return sum(int(np.size(a)) for a in jax.tree_util.tree_leaves(params))


def test_bad_input_is_refused_before_any_work(params):
    with pytest.raises(ValueError, match="expected a trimesh.Trimesh"):
        jaxdenoise.denoise(np.zeros((3, 3)), params, CONFIG)
    broken = noisy_sphere(1)
    vertices = broken.vertices.copy()
    vertices[0] = np.inf
    with pytest.raises(ValueError, match="non-finite"):
        jaxdenoise.denoise(trimesh.Trimesh(vertices, broken.faces, process=False), params, CONFIG)


def test_face_order_does_not_change_the_result(params):
    # Faces are put in a canonical (Morton) order inside, and the network is equivariant, so a
    # permutation of the input's faces permutes nothing in the output vertices.
    noisy = noisy_sphere(3)
    order = np.random.default_rng(1).permutation(len(noisy.faces))
    options = jaxdenoise.DenoiseOptions(iterations=10)
    a = jaxdenoise.denoise(noisy, params, CONFIG, options)
    b = jaxdenoise.denoise(trimesh.Trimesh(noisy.vertices, noisy.faces[order], process=False), params, CONFIG, options)
    np.testing.assert_allclose(b.vertices, a.vertices, atol=1e-6)
    np.testing.assert_array_equal(b.faces, noisy.faces[order])


def test_uv_seam_copies_move_together(params):
    noisy = noisy_sphere(2)
    # Every face with its own three vertices, as an OBJ with per-face texture coordinates.
    split = trimesh.Trimesh(noisy.vertices[noisy.faces].reshape(-1, 3), np.arange(3 * len(noisy.faces)).reshape(-1, 3), process=False)
    options = jaxdenoise.DenoiseOptions(iterations=10)
    whole = jaxdenoise.denoise(noisy, params, CONFIG, options)
    out = jaxdenoise.denoise(split, params, CONFIG, options)
    np.testing.assert_allclose(out.vertices, whole.vertices[noisy.faces].reshape(-1, 3), atol=1e-6)


def test_patched_inference_covers_every_face_and_agrees_with_whole_mesh(params):
    noisy = noisy_sphere(4)  # 5120 faces
    prepared = jm.prepare(noisy)
    whole = jaxdenoise.predict_normals(prepared, params, CONFIG)
    fits = jaxdenoise.predict_normals(prepared, params, CONFIG, jaxdenoise.DenoiseOptions(patch_faces=len(noisy.faces)))
    np.testing.assert_array_equal(fits, whole)  # one patch is the whole mesh
    patched = jaxdenoise.predict_normals(prepared, params, CONFIG, jaxdenoise.DenoiseOptions(patch_faces=2000, halo_rings=6))
    np.testing.assert_allclose(np.linalg.norm(patched, axis=1), 1.0, atol=1e-5)
    angle = np.degrees(np.arccos(np.clip((patched * whole).sum(1), -1, 1)))
    # Patches are coarsened on their own, so clusters differ near their borders; the bulk of
    # the faces must see nearly the same context as in the whole mesh.
    assert np.median(angle) < 1.0, np.median(angle)


def test_meshes_of_similar_size_reuse_one_compiled_network(params):
    pipeline._apply.clear_cache()
    for seed in range(3):
        jaxdenoise.predict_normals(jm.prepare(noisy_sphere(3, seed=seed)), params, CONFIG)
    assert pipeline._apply._cache_size() == 1


def test_components_boundaries_and_non_manifold_edges_are_handled(params):
    a = noisy_sphere(2)
    b = noisy_sphere(2, seed=3)
    b.apply_translation([3.0, 0.0, 0.0])
    # An open boundary: half of the second sphere; a non-manifold edge: a fin on the first
    # sphere's first edge, so three faces share it.
    half = trimesh.Trimesh(b.vertices, b.faces[: len(b.faces) // 2], process=False)
    both = trimesh.util.concatenate([a, half])
    i, j = a.faces[0, :2]
    fin_tip = both.vertices[[i, j]].mean(axis=0) * 1.5
    vertices = np.vstack([both.vertices, fin_tip])
    faces = np.vstack([both.faces, [[i, j, len(both.vertices)]]])
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert counts.max() == 3 and (counts == 1).any()  # really non-manifold, really open
    tricky = trimesh.Trimesh(vertices, faces, process=False)
    out = jaxdenoise.denoise(tricky, params, CONFIG, jaxdenoise.DenoiseOptions(iterations=10))
    np.testing.assert_array_equal(out.faces, faces)
    assert np.isfinite(out.vertices).all()
    # The two components stay apart: no vertex of one moved onto the other.
    assert out.vertices[: len(a.vertices), 0].max() < 1.5 < out.vertices[len(a.vertices) : len(both.vertices), 0].min()


def test_default_iterations_are_the_count_measured_best_on_the_training_meshes():
    # DENOISE_ITERATIONS is a measured choice: the count with the lowest mean angular error over
    # the training meshes in the committed benchmark. Re-running it with other weights and getting
    # another count must not leave the default behind.
    from pathlib import Path
    import json

    results = Path(__file__).parent.parent / "benchmarks" / "results" / "inference_options_train.json"
    if not results.is_file():
        pytest.skip("benchmarks/results/inference_options_train.json is not in this checkout")
    rows = [r for r in json.loads(results.read_text())["rows"]
            if r["metric"] == "angular_error_mean" and r["frame_averaging"] == pipeline.DenoiseOptions().frame_averaging]
    best = min(rows, key=lambda r: r["value"])
    assert pipeline.DenoiseOptions().iterations == pipeline.DENOISE_ITERATIONS == best["iterations"]
    paper = next(r for r in rows if r["iterations"] == 60)
    assert best["value"] < paper["value"]


def test_the_command_line_uses_the_library_defaults_unless_told():
    from jaxdenoise import cli

    args = cli._parser().parse_args(["denoise", "in.obj", "out.obj"])
    assert cli._options(args) == pipeline.DenoiseOptions()
    args = cli._parser().parse_args(["denoise", "in.obj", "out.obj", "--iterations", "60", "--frame-averaging",
                                     "random", "--rotations", "4"])
    assert cli._options(args) == pipeline.DenoiseOptions(iterations=60, frame_averaging="random", frame_rotations=4)
    for choice in ("none", "bilateral", "adaptive"):
        args = cli._parser().parse_args(["denoise", "in.obj", "out.obj", "--refinement", choice])
        assert cli._options(args) == pipeline.DenoiseOptions(refinement=choice)
