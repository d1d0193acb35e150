"""The public pipeline (``jaxdenoise.pipeline``): from a trimesh.Trimesh to a new, denoised one;
patches, compiled programs, test-time frame averaging (``DenoiseOptions.frame_averaging``) and
the multi-scale update."""

import json
import os
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import trimesh

import jaxdenoise
from jaxdenoise import features, frame, graph, mesh, noise_level, pipeline, unet, vertex_update
from tests.helpers import TINY

# The tests run these networks (one program per padded shape): the paper's, which sees absolute
# coordinates (so an untrained one gives each patch what it gives the whole mesh), one in the
# principal-axis frame for the frame averaging, and its multi-scale version.
NET = TINY
FRAMED = TINY.replace(frame="principal_axes")
MULTI = FRAMED.replace(multi_scale=True)


@pytest.fixture(scope="module")
def params():
    return unet.init_params(jax.random.key(0), NET)


@pytest.fixture(scope="module")
def framed_params():
    return unet.init_params(jax.random.key(0), FRAMED)


@pytest.fixture(scope="module")
def multi_params():
    return unet.init_params(jax.random.key(1), MULTI)


def skewed_ellipsoid(noise: float = 0.01, seed: int = 2):
    """An ellipsoid with distinct axes, skewed along x (so its principal frame is unique), with a
    little noise: ``(noisy vertices, clean vertices, faces)`` (1280 faces)."""
    ico = trimesh.creation.icosphere(3)
    vertices = np.asarray(ico.vertices) * np.array([1.6, 1.0, 0.7])
    vertices = vertices + 0.1 * vertices[:, :1] ** 2
    noisy = vertices + noise * np.random.default_rng(seed).normal(size=vertices.shape)
    return noisy, vertices, np.asarray(ico.faces)


def noisy_mesh(noise: float = 0.01, seed: int = 2) -> trimesh.Trimesh:
    noisy, _, faces = skewed_ellipsoid(noise, seed)
    return trimesh.Trimesh(noisy, faces, process=False)


@pytest.fixture(scope="module")
def inputs():
    noisy, _, faces = skewed_ellipsoid()
    return features.network_inputs(noisy, faces)


def n_real(inputs) -> int:
    return int(np.asarray(inputs.hierarchy.graphs[0].node_mask).sum())


def test_returns_a_new_mesh_with_the_same_faces_and_leaves_the_input_alone(params):
    noisy = noisy_mesh()
    vertices, faces = noisy.vertices.copy(), noisy.faces.copy()
    out = jaxdenoise.denoise(noisy, params, NET, jaxdenoise.DenoiseOptions(iterations=5))
    assert out is not noisy
    np.testing.assert_array_equal(out.faces, faces)
    assert out.vertices.shape == vertices.shape and np.isfinite(out.vertices).all()
    assert not np.allclose(out.vertices, vertices)  # it moved something
    np.testing.assert_array_equal(noisy.vertices, vertices)
    np.testing.assert_array_equal(noisy.faces, faces)


def test_without_parameters_or_bundled_weights_it_says_none_are_bundled(monkeypatch):
    # A checkout without jaxdenoise/weights/: no bundled file at all, the routes' networks included.
    monkeypatch.setattr(pipeline.weights, "_resource_bytes", lambda name: None)
    pipeline.routing._bundled.cache_clear()
    with pytest.raises(ValueError, match="no trained weights are bundled"):
        jaxdenoise.denoise(trimesh.creation.icosphere(1))
    pipeline.routing._bundled.cache_clear()


def test_the_shipped_weights_denoise_lowers_the_error_of_a_noisy_shape():
    from jaxdenoise import metrics, noise, procedural, weights

    if weights.bundled_bytes() is None:
        pytest.skip("this checkout ships no weights (jaxdenoise/weights/model.msgpack)")
    _, clean = procedural.procedural_mesh("cad", n_faces=3000, seed=5)
    noisy = noise.add_noise(clean, "n2", seed=5)
    result = jaxdenoise.denoise(noisy)  # the bundled model, by default
    before, after = metrics.mean_angular_error(noisy, clean), metrics.mean_angular_error(result, clean)
    # n2 noise is about 20 degrees; a trained model brings it to a few (an untrained one does not).
    assert after < 0.5 * before, (before, after)


def test_bad_input_is_refused_before_any_work(params):
    with pytest.raises(ValueError, match="expected a trimesh.Trimesh"):
        jaxdenoise.denoise(np.zeros((3, 3)), params, NET)
    broken = trimesh.creation.icosphere(1)
    vertices = broken.vertices.copy()
    vertices[0] = np.inf
    with pytest.raises(ValueError, match="non-finite"):
        jaxdenoise.denoise(trimesh.Trimesh(vertices, broken.faces, process=False), params, NET)


def test_face_order_does_not_change_the_result(params):
    # Faces are put in a canonical (Morton) order inside, and the network is equivariant, so a
    # permutation of the input's faces permutes nothing in the output vertices.
    noisy = noisy_mesh()
    order = np.random.default_rng(1).permutation(len(noisy.faces))
    options = jaxdenoise.DenoiseOptions(iterations=10)
    a = jaxdenoise.denoise(noisy, params, NET, options)
    b = jaxdenoise.denoise(trimesh.Trimesh(noisy.vertices, noisy.faces[order], process=False), params, NET, options)
    np.testing.assert_allclose(b.vertices, a.vertices, atol=1e-6)
    np.testing.assert_array_equal(b.faces, noisy.faces[order])


def test_uv_seam_copies_move_together(params):
    noisy = noisy_mesh()
    # Every face with its own three vertices, as an OBJ with per-face texture coordinates.
    split = trimesh.Trimesh(noisy.vertices[noisy.faces].reshape(-1, 3), np.arange(3 * len(noisy.faces)).reshape(-1, 3),
                            process=False)
    options = jaxdenoise.DenoiseOptions(iterations=10)
    whole = jaxdenoise.denoise(noisy, params, NET, options)
    out = jaxdenoise.denoise(split, params, NET, options)
    np.testing.assert_allclose(out.vertices, whole.vertices[noisy.faces].reshape(-1, 3), atol=1e-6)


def test_patched_inference_covers_every_face_and_agrees_with_whole_mesh(params):
    prepared = mesh.prepare(noisy_mesh())
    whole = jaxdenoise.predict_normals(prepared, params, NET)
    fits = jaxdenoise.predict_normals(prepared, params, NET, jaxdenoise.DenoiseOptions(patch_faces=prepared.n_faces))
    np.testing.assert_array_equal(fits, whole)  # one patch is the whole mesh
    patched = jaxdenoise.predict_normals(prepared, params, NET, jaxdenoise.DenoiseOptions(patch_faces=800, halo_rings=4))
    np.testing.assert_allclose(np.linalg.norm(patched, axis=1), 1.0, atol=1e-5)
    assert not np.array_equal(patched, whole)  # really patched
    angle = np.degrees(np.arccos(np.clip((patched * whole).sum(1), -1, 1)))
    # Patches are coarsened on their own, so clusters differ near their borders; the bulk of
    # the faces must see nearly the same context as in the whole mesh.
    assert np.median(angle) < 1.0, np.median(angle)


def test_meshes_of_similar_size_reuse_one_compiled_network(params, monkeypatch):
    # The network is traced (and compiled) once per padded shape: count the traces. Meshes of one
    # size fall in the same padded shapes whatever their noise, so three of them trace at most
    # once (none where another test here compiled that shape already).
    traces = []
    apply = unet.apply

    def counting(*args, **kwargs):
        traces.append(1)
        return apply(*args, **kwargs)

    monkeypatch.setattr(unet, "apply", counting)
    for seed in (0, 1, 3):
        jaxdenoise.predict_normals(mesh.prepare(noisy_mesh(seed=seed)), params, NET)
    assert len(traces) <= 1


def test_components_boundaries_and_non_manifold_edges_are_handled(params):
    a = trimesh.creation.icosphere(2)
    b = trimesh.creation.icosphere(2)
    b.apply_translation([3.0, 0.0, 0.0])
    # An open boundary: half of the second sphere; a non-manifold edge: a fin on the first
    # sphere's first edge, so three faces share it.
    half = trimesh.Trimesh(b.vertices, b.faces[: len(b.faces) // 2], process=False)
    both = trimesh.util.concatenate([a, half])
    i, j = a.faces[0, :2]
    fin_tip = both.vertices[[i, j]].mean(axis=0) * 1.5
    vertices = np.vstack([both.vertices, fin_tip])
    vertices = vertices + 0.01 * np.random.default_rng(0).normal(size=vertices.shape)
    faces = np.vstack([both.faces, [[i, j, len(both.vertices)]]])
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert counts.max() == 3 and (counts == 1).any()  # really non-manifold, really open
    tricky = trimesh.Trimesh(vertices, faces, process=False)
    out = jaxdenoise.denoise(tricky, params, NET, jaxdenoise.DenoiseOptions(iterations=10))
    np.testing.assert_array_equal(out.faces, faces)
    assert np.isfinite(out.vertices).all()
    # The two components stay apart: no vertex of one moved onto the other.
    assert out.vertices[: len(a.vertices), 0].max() < 1.5 < out.vertices[len(a.vertices) : len(both.vertices), 0].min()


def test_default_iterations_are_the_count_measured_best_on_the_training_meshes():
    # DENOISE_ITERATIONS is a measured choice: the count with the lowest mean angular error over
    # the training meshes in the committed benchmark. Re-running it with other weights and getting
    # another count must not leave the default behind.
    results = Path(__file__).parent.parent / "benchmarks" / "results" / "inference_options_train.json"
    if not results.is_file():
        pytest.skip("benchmarks/results/inference_options_train.json is not in this checkout")
    rows = [r for r in json.loads(results.read_text())["rows"]
            if r["metric"] == "angular_error_mean" and r["frame_averaging"] == pipeline.DenoiseOptions().frame_averaging]
    best = min(rows, key=lambda r: r["value"])
    assert pipeline.DenoiseOptions().iterations == pipeline.DENOISE_ITERATIONS == best["iterations"]
    paper = next(r for r in rows if r["iterations"] == 60)
    assert best["value"] < paper["value"]


def test_the_compilation_cache_goes_where_it_is_told_unless_one_is_set_or_it_is_off(tmp_path):
    # In a process of its own: the cache directory is a process-wide JAX setting.
    code = f"""
import os, jax
from pathlib import Path
from jaxdenoise import pipeline
os.environ["JAXDENOISE_CACHE"] = "off"
assert pipeline.enable_compilation_cache() is None and not jax.config.jax_compilation_cache_dir
del os.environ["JAXDENOISE_CACHE"]
first = Path(r"{tmp_path}") / "first"
assert pipeline.enable_compilation_cache(first) == first and first.is_dir()
assert jax.config.jax_compilation_cache_dir == str(first)
assert pipeline.enable_compilation_cache(Path(r"{tmp_path}") / "second") == first  # already set: kept
"""
    env = {k: v for k, v in os.environ.items() if k != "JAXDENOISE_CACHE"}
    subprocess.run([sys.executable, "-c", code], check=True, env=env)  # its errors show in the report


# --------------------------------------------------------------------------- frame averaging


def test_the_average_is_unit_zero_on_padding_and_the_normalised_sum_over_the_sign_choices(framed_params, inputs):
    averaged = np.asarray(pipeline.averaged_outputs(framed_params, FRAMED, inputs, pipeline.DenoiseOptions(frame_averaging="signs")))
    n = n_real(inputs)
    assert n < averaged.shape[0]  # the test needs padding rows
    np.testing.assert_allclose(np.linalg.norm(averaged[:n], axis=1), 1.0, atol=1e-5)
    assert np.all(averaged[n:] == 0.0)
    hierarchy = graph.to_device(inputs.hierarchy)
    total = sum(np.asarray(pipeline.apply_network(framed_params, inputs.features, hierarchy, FRAMED, jnp.asarray(r)))
                for r in frame.AXIS_SIGNS)
    np.testing.assert_allclose(averaged[:n], total[:n] / np.linalg.norm(total[:n], axis=1, keepdims=True), atol=1e-5)
    once = np.asarray(pipeline.averaged_outputs(framed_params, FRAMED, inputs, pipeline.DenoiseOptions()))
    np.testing.assert_array_equal(once, np.asarray(pipeline.apply_network(framed_params, inputs.features, hierarchy, FRAMED)))
    assert np.abs(once[:n] - averaged[:n]).max() > 1e-3


def test_sign_averaging_does_not_depend_on_the_signs_the_frame_chose(framed_params, inputs):
    # Flip two of the principal axes by hand (as a different third-moment sign would) by running
    # each sign choice with an extra flip in front: the average over the four is the same.
    hierarchy = graph.to_device(inputs.hierarchy)
    n = n_real(inputs)

    def average(extra):
        total = sum(np.asarray(pipeline.apply_network(framed_params, inputs.features, hierarchy, FRAMED, jnp.asarray(s @ extra)))
                    for s in frame.AXIS_SIGNS)[:n]
        return total / np.linalg.norm(total, axis=1, keepdims=True)

    flip = frame.AXIS_SIGNS[2]
    np.testing.assert_allclose(average(flip), average(np.eye(3, dtype=np.float32)), atol=5e-4)  # float32 sums
    one_choice = np.asarray(pipeline.apply_network(framed_params, inputs.features, hierarchy, FRAMED, jnp.asarray(flip)))[:n]
    plain = np.asarray(pipeline.apply_network(framed_params, inputs.features, hierarchy, FRAMED))[:n]
    assert np.abs(one_choice - plain).max() > 1e-2  # one pass does depend on it


def test_the_average_stays_rotation_equivariant_in_the_principal_frame(framed_params, inputs):
    from scipy.spatial.transform import Rotation

    turn = Rotation.random(random_state=9).as_matrix().astype(np.float32)
    turned_inputs = inputs._replace(features=np.asarray(frame.to_frame(jnp.asarray(inputs.features), turn)))
    options = pipeline.DenoiseOptions(frame_averaging="signs")
    n = n_real(inputs)
    plain = np.asarray(pipeline.averaged_outputs(framed_params, FRAMED, inputs, options))[:n]
    turned = np.asarray(pipeline.averaged_outputs(framed_params, FRAMED, turned_inputs, options))[:n]
    np.testing.assert_allclose(turned, plain @ turn.T, atol=1e-4)


def test_multi_scale_networks_average_every_level(multi_params, inputs):
    once = pipeline.averaged_outputs(multi_params, MULTI, inputs, pipeline.DenoiseOptions())
    averaged = pipeline.averaged_outputs(multi_params, MULTI, inputs, pipeline.DenoiseOptions(frame_averaging="signs"))
    assert len(averaged) == 3
    for level, (a, b, g) in enumerate(zip(averaged, once, inputs.hierarchy.graphs)):
        mask = np.asarray(g.node_mask)
        np.testing.assert_allclose(np.linalg.norm(np.asarray(a)[mask], axis=1), 1.0, atol=1e-5)
        assert np.asarray(a).shape == np.asarray(b).shape, level
        assert np.abs(np.asarray(a)[mask] - np.asarray(b)[mask]).max() > 1e-3, level


def test_denoise_with_sign_averaging_changes_the_result_and_leaves_the_input_alone(framed_params):
    mesh_in = noisy_mesh()
    before = mesh_in.vertices.copy()
    once = pipeline.denoise(mesh_in, framed_params, FRAMED, pipeline.DenoiseOptions(iterations=5))
    averaged = pipeline.denoise(mesh_in, framed_params, FRAMED, pipeline.DenoiseOptions(iterations=5, frame_averaging="signs"))
    np.testing.assert_array_equal(mesh_in.vertices, before)
    np.testing.assert_array_equal(averaged.faces, mesh_in.faces)
    assert averaged.vertices.shape == once.vertices.shape
    assert not np.allclose(averaged.vertices, once.vertices)


# --------------------------------------------------------------------------- multi-scale


def test_multiscale_denoise_is_eq_9_10_on_the_networks_levels(multi_params):
    noisy = noisy_mesh()
    # Eq. 9-10 alone: without the refinement that denoise runs after any vertex update by default.
    options = pipeline.DenoiseOptions(multiscale_iterations=(5, 3, 2), refinement="none", noise_bound=None)
    result = pipeline.denoise(noisy, multi_params, MULTI, options)
    # The same thing by hand: the network's three outputs, its clusters, Morton rows throughout.
    prepared = mesh.prepare(noisy)
    inputs = features.network_inputs(prepared.vertices, prepared.faces, options.graph_kind, options.seed)
    outputs = pipeline.apply_network(multi_params, inputs.features, graph.to_device(inputs.hierarchy), MULTI)
    counts = [int(g.node_mask.sum()) for g in inputs.hierarchy.graphs]
    normals = [np.asarray(o, dtype=np.float64)[:n] for o, n in zip(outputs, counts)]
    clusters = [np.asarray(c)[:n] for c, n in zip(inputs.hierarchy.clusters, counts)]
    by_hand = vertex_update.multiscale_update(prepared.vertices, prepared.faces[inputs.order], normals, clusters,
                                              (5, 3, 2))
    np.testing.assert_allclose(result.vertices, prepared.to_caller_frame(by_hand), atol=1e-5)
    assert not np.allclose(result.vertices, noisy.vertices)
    with pytest.raises(ValueError, match="multi_scale=True"):
        pipeline.predict_multiscale(prepared, multi_params, FRAMED)


def test_multiscale_prediction_by_patches_partitions_the_whole_mesh(multi_params):
    noisy = noisy_mesh()
    prepared = mesh.prepare(noisy)
    whole = pipeline.predict_multiscale(prepared, multi_params, MULTI, pipeline.DenoiseOptions())
    options = pipeline.DenoiseOptions(patch_faces=800, halo_rings=2)
    split = pipeline.predict_multiscale(prepared, multi_params, MULTI, options)
    n1, n2 = split.normals[1].shape[0], split.normals[2].shape[0]
    assert split.normals[0].shape == (prepared.n_faces, 3) and n1 > whole.normals[1].shape[0]  # several patches
    np.testing.assert_allclose(np.linalg.norm(split.normals[0], axis=1), 1.0, atol=1e-5)
    assert split.clusters[0].min() >= 0 and split.clusters[0].max() < n1
    assert split.clusters[1].shape == (n1,) and split.clusters[1].max() < n2
    result = pipeline.denoise(noisy, multi_params, MULTI, options)
    assert np.isfinite(result.vertices).all() and result.vertices.shape == noisy.vertices.shape


def test_progress_reports_every_stage_in_order_and_every_patch():
    params = unet.init_params(jax.random.key(0), NET)
    events = []
    options = jaxdenoise.DenoiseOptions(patch_faces=800, halo_rings=4)
    prepared = mesh.prepare(noisy_mesh())
    n_patches = len(pipeline._patches_of(prepared, options))
    assert n_patches > 1
    pipeline.denoise(noisy_mesh(), params, NET, options, progress=lambda *event: events.append(event))
    network = [e for e in events if e[0] == "network"]
    assert network == [("network", k, n_patches) for k in range(1, n_patches + 1)]
    assert [e[0] for e in events if e[0] != "network"] == ["prepare", "vertex update", "refinement", "noise bound"]
    assert events.index(network[-1]) < events.index(("vertex update", 1, 1))


def test_progress_does_not_change_the_result():
    params = unet.init_params(jax.random.key(0), NET)
    options = jaxdenoise.DenoiseOptions(patch_faces=800, halo_rings=4)
    quiet = pipeline.denoise(noisy_mesh(), params, NET, options)
    told = pipeline.denoise(noisy_mesh(), params, NET, options, progress=lambda *event: None)
    np.testing.assert_array_equal(quiet.vertices, told.vertices)


# Real scans (paper 7.3): the border channel, depth-only motion, meshes that are all border.

BORDER = NET.replace(border_channel=True, in_features=7)


@pytest.fixture(scope="module")
def border_params():
    return unet.init_params(jax.random.key(2), BORDER)


def open_ellipsoid():
    """The noisy skewed ellipsoid with its top cut off: an open mesh with one hole."""
    noisy, _, faces = skewed_ellipsoid()
    keep = noisy[faces].mean(axis=1)[:, 2] < 0.4
    return trimesh.Trimesh(noisy, faces[keep], process=False)


def _captured_borders(monkeypatch):
    """Records the border channel the pipeline gives ``features.network_inputs``, per call."""
    seen = []
    real = features.network_inputs

    def spy(vertices, faces, graph_kind="extended", seed=0, border=None, noise=None):
        seen.append((np.asarray(vertices)[faces], None if border is None else np.asarray(border).copy()))
        return real(vertices, faces, graph_kind, seed, border, noise)

    monkeypatch.setattr(features, "network_inputs", spy)
    return seen


def test_the_border_channel_marks_the_mesh_s_border_not_the_outline_of_a_patch(border_params, monkeypatch):
    prepared = mesh.prepare(open_ellipsoid())
    border = mesh.border_faces(prepared.faces)
    assert 0 < border.sum() < len(border)
    seen = _captured_borders(monkeypatch)
    options = jaxdenoise.DenoiseOptions(patch_faces=400, halo_rings=2)
    normals = jaxdenoise.predict_normals(prepared, border_params, BORDER, options)
    assert len(seen) > 1 and np.isfinite(normals).all()
    # Patches number their vertices anew: faces are found again by their corners' positions.
    rows = {prepared.vertices[f].tobytes(): i for i, f in enumerate(prepared.faces)}
    for corners, patch_border in seen:
        ids = np.array([rows[c.tobytes()] for c in corners])
        np.testing.assert_array_equal(patch_border, border[ids])
        # Each patch has an outline of its own, with more faces than the mesh's border in it.
        assert mesh.border_faces(prepared.faces[ids]).sum() > patch_border.sum()


def test_the_border_channel_changes_the_network_s_output(border_params):
    prepared = mesh.prepare(open_ellipsoid())
    inputs = features.network_inputs(prepared.vertices, prepared.faces, border=mesh.border_faces(prepared.faces))
    assert inputs.features.shape[1] == 7
    unmarked = inputs.features.copy()
    unmarked[:, 6] = 0.0
    hierarchy = graph.to_device(inputs.hierarchy)
    marked_out = np.asarray(pipeline.apply_network(border_params, inputs.features, hierarchy, BORDER))
    unmarked_out = np.asarray(pipeline.apply_network(border_params, unmarked, hierarchy, BORDER))
    assert np.abs(marked_out - unmarked_out).max() > 1e-4


def test_a_network_without_the_border_channel_gets_six_inputs(params, monkeypatch):
    seen = _captured_borders(monkeypatch)
    jaxdenoise.predict_normals(mesh.prepare(open_ellipsoid()), params, NET)
    assert [b for _, b in seen] == [None]


@pytest.mark.parametrize("refinement", ["adaptive", "none"])
def test_with_a_view_direction_denoise_moves_every_vertex_along_it_only(params, refinement):
    noisy = open_ellipsoid()
    direction = np.array([0.2, -0.4, 1.0])
    options = jaxdenoise.DenoiseOptions(iterations=10, refinement=refinement, view_direction=tuple(direction))
    out = jaxdenoise.denoise(noisy, params, NET, options)
    moved = out.vertices - noisy.vertices
    scale = np.linalg.norm(np.ptp(noisy.vertices, axis=0))
    assert np.abs(moved).max() > 1e-3 * scale
    assert np.abs(np.cross(moved, direction / np.linalg.norm(direction))).max() < 1e-6 * scale
    free = jaxdenoise.denoise(noisy, params, NET, options.__class__(iterations=10, refinement=refinement))
    assert np.abs(np.cross(free.vertices - noisy.vertices, direction)).max() > 1e-3 * scale


def test_with_a_camera_denoise_moves_every_vertex_along_its_ray_from_the_camera(multi_params):
    # Far from the unit frame, so that the camera must be mapped as the vertices are.
    noisy = open_ellipsoid()
    shifted = trimesh.Trimesh(noisy.vertices * 30.0 + [100.0, -50.0, 7.0], noisy.faces, process=False)
    camera = np.array([100.0, -50.0, 200.0])
    out = jaxdenoise.denoise(shifted, multi_params, MULTI, jaxdenoise.DenoiseOptions(camera=tuple(camera)))
    rays = shifted.vertices - camera
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    moved = out.vertices - shifted.vertices
    assert np.abs(moved).max() > 1e-3
    assert np.abs(np.cross(moved, rays)).max() < 1e-5 * 30.0


def test_a_camera_at_a_vertex_is_refused(params):
    noisy = open_ellipsoid()
    with pytest.raises(ValueError, match="camera position"):
        jaxdenoise.denoise(noisy, params, NET, jaxdenoise.DenoiseOptions(camera=tuple(noisy.vertices[noisy.faces[0, 0]])))


def test_a_mesh_whose_every_face_is_on_its_border_comes_back_unchanged_with_a_warning(params):
    # A strip one triangle wide along a wavy line: every triangle has an edge on the outline.
    n = 80
    x = np.arange(n + 1, dtype=np.float64)
    rng = np.random.default_rng(0)
    bottom = np.stack([x, np.zeros_like(x), np.sin(x / 5)], axis=1)
    vertices = np.concatenate([bottom, bottom + [0.0, 1.0, 0.0]]) + 0.05 * rng.normal(size=(2 * n + 2, 3))
    b, t = np.arange(n), np.arange(n) + n + 1
    faces = np.concatenate([np.stack([b, b + 1, t], 1), np.stack([b + 1, t + 1, t], 1)])
    strip = trimesh.Trimesh(vertices, faces, process=False)
    assert mesh.border_faces(faces).all() and len(faces) >= mesh.MIN_COMPONENT_FACES
    with pytest.warns(mesh.MeshWarning, match=f"every one of the mesh's {len(faces)} faces has an edge on its boundary"):
        out = jaxdenoise.denoise(strip, params, NET)
    np.testing.assert_array_equal(out.vertices, vertices)
    np.testing.assert_array_equal(out.faces, faces)
    assert out is not strip and np.array_equal(strip.vertices, vertices)


# The noise channel (beyond the paper): the whole mesh's noise estimate, the same in every patch.

NOISY_NET = NET.replace(noise_channel=True, in_features=7)


def test_the_noise_channel_holds_the_whole_mesh_s_estimate_in_every_patch(monkeypatch):
    params = unet.init_params(jax.random.key(3), NOISY_NET)
    prepared = mesh.prepare(noisy_mesh())
    expected = noise_level.noise_channel(prepared.vertices, prepared.faces)
    assert expected > 0.1  # the test mesh is noisy
    seen = []
    real = features.network_inputs

    def spy(vertices, faces, graph_kind="extended", seed=0, border=None, noise=None):
        seen.append(noise)
        return real(vertices, faces, graph_kind, seed, border, noise)

    monkeypatch.setattr(features, "network_inputs", spy)
    options = jaxdenoise.DenoiseOptions(patch_faces=800, halo_rings=4)
    normals = jaxdenoise.predict_normals(prepared, params, NOISY_NET, options)
    assert len(seen) > 1 and seen == [pytest.approx(expected)] * len(seen) and np.isfinite(normals).all()
    # A caller's estimate is used as it is, and it reaches the network's output.
    sigma = noise_level.noise_sigma(prepared.vertices, prepared.faces)
    np.testing.assert_array_equal(jaxdenoise.predict_normals(prepared, params, NOISY_NET, options, sigma=sigma),
                                  normals)
    assert np.abs(jaxdenoise.predict_normals(prepared, params, NOISY_NET, options, sigma=3 * sigma) - normals).max() > 1e-4
    # And denoise runs with it, on a mesh the bound leaves alone or not.
    for bound in (None, 3.0):
        out = pipeline.denoise(noisy_mesh(), params, NOISY_NET, jaxdenoise.DenoiseOptions(iterations=5, noise_bound=bound))
        assert np.isfinite(out.vertices).all() and not np.array_equal(out.vertices, noisy_mesh().vertices)
