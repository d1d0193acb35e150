"""The bilateral refinement after the vertex update (``jaxdenoise.refinement``,
``DenoiseOptions.refinement``): fixed points, creases kept, noise lowered, bad parameters refused,
and the default tied to the committed benchmark that chose it."""

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh

from jaxdenoise import mesh, pipeline, refinement, unet
from tests.helpers import TINY


def grid(n: int = 16, height=lambda x, y: 0.0 * x):
    """A triangulated square grid over [-1, 1] x [0, 1] with z = height(x, y); ``n`` is even, so
    x = 0 is a column of vertices."""
    xs, ys = np.meshgrid(np.linspace(-1.0, 1.0, n + 1), np.linspace(0.0, 1.0, n // 2 + 1), indexing="ij")
    vertices = np.stack([xs.ravel(), ys.ravel(), height(xs, ys).ravel()], axis=1)
    index = np.arange(vertices.shape[0]).reshape(xs.shape)
    a, b, c, d = index[:-1, :-1].ravel(), index[1:, :-1].ravel(), index[1:, 1:].ravel(), index[:-1, 1:].ravel()
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    return vertices, faces


def normals_of(vertices, faces):
    return mesh.face_normals_and_areas(vertices, faces)[0]


def angles(a, b):
    return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", a, b), -1.0, 1.0)))


def test_a_flat_plane_is_a_fixed_point():
    vertices, faces = grid()
    out = refinement.refine(vertices, faces)
    np.testing.assert_allclose(out, vertices, atol=1e-6)


def test_a_clean_right_angle_crease_stays_sharp_where_a_plain_mean_would_round_it():
    # z = |x|: two planes at 90 degrees meeting along x = 0.
    vertices, faces = grid(height=lambda x, y: np.abs(x))
    truth = normals_of(vertices, faces)
    kept = angles(normals_of(refinement.refine(vertices, faces), faces), truth)
    # The range weight across the crease is exp(-2 / (2 sigma_range^2)), 0.007 at 0.45.
    assert kept.max() < 1.0
    # The same filter without a range weight to speak of (a spatial mean) rounds the crease.
    rounded = angles(normals_of(refinement.refine(vertices, faces, sigma_range=100.0), faces), truth)
    assert rounded.max() > 5.0


def test_refinement_lowers_the_error_of_a_rough_plane_and_leaves_its_input_alone():
    vertices, faces = grid(n=24)
    rng = np.random.default_rng(0)
    rough = vertices + np.c_[np.zeros((len(vertices), 2)), rng.normal(0.0, 0.01, len(vertices))]
    before = rough.copy()
    out = refinement.refine(rough, faces)
    np.testing.assert_array_equal(rough, before)
    up = np.tile([0.0, 0.0, 1.0], (len(faces), 1))
    assert angles(normals_of(out, faces), up).mean() < 0.6 * angles(normals_of(rough, faces), up).mean()


@pytest.mark.parametrize("name", ["bilateral", "adaptive"])
def test_with_a_view_direction_the_refinement_moves_vertices_along_it_only(name):
    vertices, faces = grid(n=12, height=lambda x, y: 0.3 * np.abs(x))
    rough = vertices + np.random.default_rng(6).normal(0.0, 0.01, vertices.shape)
    ray = np.array([0.3, 0.1, 1.0]) / np.linalg.norm([0.3, 0.1, 1.0])
    out = refinement.run(name, rough, faces, direction=ray)
    assert np.abs(out - rough).max() > 1e-3
    assert np.abs(np.cross(out - rough, ray)).max() < 1e-6
    assert np.abs(np.cross(refinement.run(name, rough, faces) - rough, ray)).max() > 1e-3


@pytest.mark.parametrize("change, message", [
    (dict(sigma_range=0.0), "sigma_range must be a positive number, got 0.0"),
    (dict(sigma_spatial=float("nan")), "sigma_spatial must be a positive number, got nan"),
    (dict(normal_iterations=-1), "normal_iterations must be a whole number >= 0, got -1"),
    (dict(vertex_iterations=2.5), "vertex_iterations must be a whole number >= 0, got 2.5"),
])
def test_bad_parameters_are_refused_by_name(change, message):
    vertices, faces = grid()
    with pytest.raises(ValueError, match=message):
        refinement.refine(vertices, faces, **change)


def test_a_broken_mesh_is_refused_with_the_count():
    from jaxdenoise.mesh import MeshError

    vertices, faces = grid()
    with pytest.raises(MeshError, match=f"1 of {len(faces)} faces index missing vertices"):
        refinement.refine(vertices, np.vstack([faces, [0, 1, len(vertices)]])[1:])
    broken = vertices.copy()
    broken[3] = np.nan
    with pytest.raises(MeshError, match="1 of .* vertices used by faces have non-finite coordinates"):
        refinement.refine(broken, faces)
    with pytest.raises(MeshError, match="1 of .* vertices used by faces have non-finite coordinates"):
        refinement.refine_adaptive(broken, faces)


@pytest.fixture(scope="module")
def crease_update():
    """A noisy 0.3-slope crease, a random-weight network, and the mesh after the plain vertex
    update at denoise's iterations (prepared coordinates): what every refinement starts from."""
    import jax

    from jaxdenoise import vertex_update

    vertices, faces = grid(n=12, height=lambda x, y: 0.3 * np.abs(x))
    rng = np.random.default_rng(1)
    noisy = trimesh.Trimesh(vertices + rng.normal(0.0, 0.01, vertices.shape), faces, process=False)
    config = TINY
    params = unet.init_params(jax.random.key(0), config)
    prepared = mesh.prepare(noisy)
    options = pipeline.DenoiseOptions(refinement="none", noise_bound=None)
    normals = pipeline.predict_normals(prepared, params, config, options)
    updated = vertex_update.update_vertices(prepared.vertices, prepared.faces, normals, iterations=options.iterations)
    return noisy, params, config, prepared, updated


def test_denoise_with_the_bilateral_refinement_refines_and_none_is_the_plain_vertex_update(crease_update):
    noisy, params, config, prepared, updated = crease_update
    faces = np.asarray(noisy.faces)
    plain = pipeline.denoise(noisy, params, config, pipeline.DenoiseOptions(refinement="none", noise_bound=None))
    refined = pipeline.denoise(noisy, params, config, pipeline.DenoiseOptions(refinement="bilateral", noise_bound=None))
    np.testing.assert_allclose(plain.vertices, prepared.to_trimesh(updated, faces).vertices, atol=1e-6)
    expected = prepared.to_trimesh(refinement.refine(updated, prepared.faces), faces)
    np.testing.assert_allclose(refined.vertices, expected.vertices, atol=1e-6)
    assert np.abs(refined.vertices - plain.vertices).max() > 1e-4


def test_an_unknown_refinement_is_refused():
    with pytest.raises(ValueError, match="refinement must be one of .* got 'median'"):
        pipeline.DenoiseOptions(refinement="median")
    with pytest.raises(ValueError, match="refinement must be one of .* got 'median'"):
        refinement.run("median", *grid())


def test_run_names_each_refinement():
    vertices, faces = grid(n=12, height=lambda x, y: 0.3 * np.abs(x))
    rough = vertices + np.random.default_rng(5).normal(0.0, 0.01, vertices.shape)
    none = refinement.run("none", rough, faces)
    np.testing.assert_array_equal(none, rough)
    assert none.dtype == np.float64
    np.testing.assert_array_equal(refinement.run("bilateral", rough, faces),
                                  refinement.refine(rough, faces, **refinement.REFINEMENT))
    np.testing.assert_array_equal(refinement.run("adaptive", rough, faces), refinement.refine_adaptive(rough, faces))
    assert not np.allclose(refinement.run("bilateral", rough, faces), rough)
    assert set(refinement.REFINEMENTS) == {"adaptive", "bilateral", "none"}


def test_the_default_refinement_is_the_setting_measured_best_on_the_training_meshes():
    # REFINEMENT is a measured choice: re-running the benchmark with other weights and getting
    # another setting must not leave the default behind.
    results = Path(__file__).parent.parent / "benchmarks" / "results" / "refinement_train.json"
    if not results.is_file():
        pytest.skip("benchmarks/results/refinement_train.json is not in this checkout")
    rows = [r for r in json.loads(results.read_text())["rows"] if r["metric"] == "angular_error_mean"]
    best = min(rows, key=lambda r: r["value"])
    assert {k: best.get(k) for k in refinement.REFINEMENT} == refinement.REFINEMENT
    none = next(r for r in rows if r["refinement"] == "none")
    assert best["value"] < none["value"]


# --------------------------------------------------------------------------- adaptive refinement


def test_the_flat_share_counts_the_edge_pairs_that_do_not_bend():
    vertices, faces = grid()
    assert refinement.flat_share(vertices, faces) == 1.0
    # z = |x| with n = 16: 8 columns of squares on each side, 8 rows (n // 2). Pairs sharing an
    # edge: the diagonal in each of the 128 squares, plus 15 x 8 vertical and 16 x 7 horizontal
    # edges between squares; only the 8 vertical edges on x = 0 cross the crease.
    vertices, faces = grid(height=lambda x, y: np.abs(x))
    pairs = 16 * 8 + 15 * 8 + 16 * 7
    assert refinement.flat_share(vertices, faces) == pytest.approx((pairs - 8) / pairs)
    # A sphere bends everywhere, by more than FLAT_ANGLE between neighbours at this resolution.
    sphere = trimesh.creation.icosphere(subdivisions=3)
    assert refinement.flat_share(sphere.vertices, sphere.faces) == 0.0


def test_the_flat_share_ignores_face_order_rotation_and_scale_and_counts_degenerate_faces_as_bent():
    vertices, faces = grid(height=lambda x, y: np.abs(x) + 0.05 * np.sin(4 * y))
    share = refinement.flat_share(vertices, faces)
    assert 0.0 < share < 1.0
    rotation = trimesh.transformations.random_rotation_matrix(np.random.default_rng(2).random(3))[:3, :3]
    order = np.random.default_rng(3).permutation(len(faces))
    assert refinement.flat_share(3.0 * vertices @ rotation.T, faces[order]) == pytest.approx(share)
    flat, flat_faces = grid()
    collapsed = np.vstack([flat_faces, [0, 0, 1]])  # a degenerate face sharing the edge (0, 1)
    assert refinement.flat_share(flat, collapsed) < 1.0


def test_the_adaptive_refinement_filters_flat_parts_with_the_flat_setting_and_others_with_the_general_one():
    adaptive = dict(refinement.ADAPTIVE)
    vertices, faces = grid(height=lambda x, y: np.abs(x))
    assert refinement.adaptive_setting(vertices, faces) == adaptive["flat"]
    sphere = trimesh.creation.icosphere(subdivisions=3)
    assert refinement.adaptive_setting(sphere.vertices, sphere.faces) == adaptive["general"]
    rng = np.random.default_rng(4)
    rough = sphere.vertices + rng.normal(0.0, 0.002, sphere.vertices.shape)
    before = rough.copy()
    out = refinement.refine_adaptive(rough, sphere.faces)
    np.testing.assert_array_equal(rough, before)
    expected = rough if adaptive["general"] is None else refinement.refine(rough, sphere.faces, **adaptive["general"])
    np.testing.assert_allclose(out, expected, atol=1e-12)
    # A threshold above every share sends every mesh to the general setting.
    always_general = dict(adaptive, threshold=1.0, general=dict(sigma_spatial=1.0, sigma_range=0.3,
                                                                normal_iterations=1, vertex_iterations=2))
    assert refinement.adaptive_setting(vertices, faces, always_general) == always_general["general"]
    # So does run, given that choice (as a benchmark scoring another model's tuned refinement does).
    np.testing.assert_allclose(refinement.run("adaptive", vertices, faces, adaptive=always_general),
                               refinement.refine(vertices, faces, **always_general["general"]), atol=1e-12)
    assert not np.allclose(refinement.run("adaptive", vertices, faces, adaptive=always_general),
                           refinement.run("adaptive", vertices, faces))


def test_denoise_with_the_adaptive_refinement_is_the_plain_update_then_refine_adaptive(crease_update):
    noisy, params, config, prepared, updated = crease_update
    adaptive = pipeline.denoise(noisy, params, config, pipeline.DenoiseOptions(refinement="adaptive", noise_bound=None))
    expected = prepared.to_trimesh(refinement.refine_adaptive(updated, prepared.faces), np.asarray(noisy.faces))
    np.testing.assert_allclose(adaptive.vertices, expected.vertices, atol=1e-6)


def test_the_adaptive_setting_is_the_rule_measured_best_on_the_training_meshes():
    results = Path(__file__).parent.parent / "benchmarks" / "results" / "refinement_train.json"
    if not results.is_file():
        pytest.skip("benchmarks/results/refinement_train.json is not in this checkout")
    rows = json.loads(results.read_text())["rows"]
    chosen = next(r for r in rows if r["metric"] == "adaptive_angular_error_mean")
    assert chosen["flat"] == refinement.ADAPTIVE["flat"]
    assert chosen["general"] == refinement.ADAPTIVE["general"]
    # ADAPTIVE's threshold is rounded; it must split the training cases as the measured one does.
    shares = np.array([r["value"] for r in rows if r["metric"] == "flat_share"])
    np.testing.assert_array_equal(shares > refinement.ADAPTIVE["threshold"], shares > chosen["threshold"])
    # denoise's default is the adaptive refinement because, chosen without the mesh it scores, it
    # beats the best single setting chosen the same way (leave one mesh out).
    left_out = {r["metric"]: r["value"] for r in rows if r["metric"].endswith("_left_out")}
    assert left_out["adaptive_angular_error_mean_left_out"] < left_out["single_angular_error_mean_left_out"]
    assert pipeline.DenoiseOptions().refinement == "adaptive"
