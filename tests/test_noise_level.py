"""Do no harm: the noise estimate on analytic cases, the displacement bound, and denoise with the
bundled model on the clean low-poly meshes of issue 24 and on a noisy sphere."""

import numpy as np
import pytest
import trimesh

from jaxdenoise import facet_graph, mesh, metrics, noise, noise_level, patches, pipeline, weights
from jaxdenoise.options import DenoiseOptions


def plane_grid(n=50):
    """A flat ``n x n`` grid of unit squares, each split in two, in the plane z = 0."""
    x, y = np.meshgrid(np.arange(n, dtype=float), np.arange(n, dtype=float))
    vertices = np.stack([x.ravel(), y.ravel(), np.zeros(n * n)], axis=1)
    i, j = np.meshgrid(np.arange(n - 1), np.arange(n - 1))
    a = (j * n + i).ravel()
    faces = np.concatenate([np.stack([a, a + 1, a + n + 1], 1), np.stack([a, a + n + 1, a + n], 1)])
    return vertices, faces


def random_rotation(seed):
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


@pytest.mark.parametrize("sigma", [0.02, 0.1, 0.2])
def test_on_a_noisy_plane_each_estimate_reads_the_noise_it_was_given(sigma):
    vertices, faces = plane_grid()
    noisy = vertices.copy()
    noisy[:, 2] += np.random.default_rng(1).normal(0.0, sigma, len(vertices))
    for estimate in (noise_level.smooth_sigma, noise_level.planar_sigma, noise_level.noise_sigma):
        assert estimate(noisy, faces) == pytest.approx(sigma, rel=0.12), estimate.__name__


def test_the_estimate_turns_and_scales_with_the_mesh():
    vertices, faces = plane_grid(30)
    vertices[:, 2] += np.random.default_rng(2).normal(0.0, 0.1, len(vertices))
    moved = 1e-3 * vertices @ random_rotation(3).T + np.array([5e3, -2.0, 7.0])
    assert noise_level.noise_sigma(moved, faces) == pytest.approx(1e-3 * noise_level.noise_sigma(vertices, faces),
                                                                  rel=1e-6)


@pytest.mark.parametrize("shape", [trimesh.creation.box(), trimesh.creation.box(extents=[4, 1, 0.5]),
                                   trimesh.creation.cylinder(1.0, 2.0, sections=64),
                                   trimesh.creation.icosphere(0), trimesh.creation.capsule(count=[32, 32]),
                                   trimesh.creation.cone(1.0, 2.0, sections=16),
                                   trimesh.creation.cylinder(1.0, 2.0, sections=8)],
                         ids=["cube", "long_box", "cylinder_64", "icosphere_0", "capsule", "cone_16", "cylinder_8"])
def test_a_clean_mesh_reads_as_noise_free_and_the_same_mesh_with_noise_does_not(shape):
    vertices, faces = np.asarray(shape.vertices), np.asarray(shape.faces)
    edge = np.linalg.norm(vertices[faces[:, 0]] - vertices[faces[:, 1]], axis=1).mean()
    assert noise_level.noise_sigma(vertices, faces) < 1e-3 * edge
    noisy = np.asarray(noise.add_noise(shape, "n1", seed=0).vertices)
    assert noise_level.noise_sigma(noisy, faces) > 0.02 * edge


@pytest.mark.parametrize("sigma", [0.15, 0.3])
def test_quantised_depth_reads_as_noise_and_its_clean_terraces_as_clean(sigma):
    """A depth camera's terraces (noise, then depth rounded to a step) make faces exactly coplanar
    with a neighbour on a noisy surface: the estimate must still see the noise, and the same
    plane without noise must still read as clean."""
    vertices, faces = plane_grid()
    noisy = vertices.copy()
    step = 1.5 * sigma  # a Kinect v1's depth step is about 1.5 times its noise at a metre
    noisy[:, 2] = np.round(np.random.default_rng(4).normal(0.0, sigma, len(vertices)) / step) * step
    assert noise_level.planar_sigma(noisy, faces) < noise_level.PLANAR_NOTHING  # terraces fool the planar measure
    assert noise_level.noise_sigma(noisy, faces) == pytest.approx(sigma, rel=0.2)
    clean_steps = vertices.copy()
    clean_steps[:, 2] = np.where(vertices[:, 0] < 25, 0.0, 0.5)  # two clean flats and a step
    assert noise_level.noise_sigma(clean_steps, faces) < 1e-3


def test_the_bound_shortens_only_the_displacements_beyond_it_and_keeps_their_direction():
    vertices, faces = plane_grid(20)
    vertices[:, 2] += np.random.default_rng(4).normal(0.0, 0.1, len(vertices))
    limit = 4.0 * noise_level.noise_sigma(vertices, faces)
    step = np.random.default_rng(5).normal(size=vertices.shape)
    step *= (np.linspace(0.1, 3.0, len(vertices)) * limit / np.linalg.norm(step, axis=1))[:, None]
    moved = vertices + step
    kept_start, kept_moved = vertices.copy(), moved.copy()
    out = noise_level.bound_displacement(vertices, faces, moved, 4.0)
    np.testing.assert_array_equal(vertices, kept_start)
    np.testing.assert_array_equal(moved, kept_moved)
    length = np.linalg.norm(step, axis=1)
    got = out - vertices
    np.testing.assert_allclose(got[length <= limit], step[length <= limit])
    np.testing.assert_allclose(np.linalg.norm(got[length > limit], axis=1), limit)
    cosine = np.einsum("ij,ij->i", got, step) / (np.linalg.norm(got, axis=1) * length)
    np.testing.assert_allclose(cosine, 1.0)


def test_on_a_clean_cube_nothing_may_move():
    box = trimesh.creation.box()
    moved = np.asarray(box.vertices) + 0.3
    np.testing.assert_array_equal(noise_level.bound_displacement(box.vertices, box.faces, moved), box.vertices)


@pytest.mark.parametrize("bound", [-1.0, float("nan"), float("inf"), True, "4"])
def test_a_bound_that_is_not_a_finite_number_at_least_zero_is_refused(bound):
    with pytest.raises(ValueError, match="noise_bound"):
        DenoiseOptions(noise_bound=bound)


needs_model = pytest.mark.skipif(weights.bundled_bytes() is None, reason="no bundled model in this checkout")


def harm(result, given):
    diagonal = metrics.bounding_box_diagonal(given)
    moved = np.linalg.norm(np.asarray(result.vertices) - np.asarray(given.vertices), axis=1).max() / diagonal
    return moved, metrics.mean_angular_error(result, given)


@needs_model
@pytest.mark.parametrize("shape", [trimesh.creation.cylinder(1.0, 2.0, sections=64), trimesh.creation.box(),
                                   trimesh.creation.icosphere(0)], ids=["cylinder_256_faces", "box", "icosphere_0"])
def test_a_clean_low_poly_mesh_comes_back_within_the_targets(shape):
    kept = shape.vertices.copy()
    out = pipeline.denoise(shape)
    moved, angle = harm(out, shape)
    assert moved <= 0.005 and angle <= 1.0, (moved, angle)
    np.testing.assert_array_equal(shape.vertices, kept)
    # For a network that blurs creases, the bound is what keeps it: without it the bundled
    # network's normals bend the shape (meshes below mesh.MIN_COMPONENT_FACES come back unchanged
    # anyway, too small for the network). The default's low-noise route keeps it even unbounded.
    if len(shape.faces) >= mesh.MIN_COMPONENT_FACES:
        unbounded = harm(pipeline.denoise(shape, *weights.load(), DenoiseOptions(noise_bound=None)), shape)
        assert unbounded[0] > 0.01, unbounded
        routed = harm(pipeline.denoise(shape, options=DenoiseOptions(noise_bound=None)), shape)
        assert routed[0] <= 0.005 and routed[1] <= 1.0, routed


@needs_model
def test_a_noisy_mesh_is_still_denoised():
    clean = trimesh.creation.icosphere(4)
    noisy = noise.add_noise(clean, "n2", seed=0)
    before = metrics.mean_angular_error(noisy, clean)
    after = metrics.mean_angular_error(pipeline.denoise(noisy), clean)
    unbounded = metrics.mean_angular_error(pipeline.denoise(noisy, options=DenoiseOptions(noise_bound=None)), clean)
    assert after < 0.5 * before, (before, after)
    assert after <= unbounded + 0.1, (after, unbounded)


def test_the_noise_channel_reads_the_estimate_in_units_of_the_noise_of_n2_whatever_the_mesh_s_units():
    vertices, faces = plane_grid()
    edge = mesh.mean_edge_length(vertices, faces)
    assert noise_level.noise_channel(vertices, faces) == 0.0  # clean
    rng = np.random.default_rng(4)
    noisy = vertices + np.outer(rng.normal(size=len(vertices)) * 0.2 * edge, [0.0, 0.0, 1.0])
    value = noise_level.noise_channel(noisy, faces)
    expected = noise_level.noise_sigma(noisy, faces) / mesh.mean_edge_length(noisy, faces) / noise_level.NOISE_CHANNEL_UNIT
    assert value == pytest.approx(expected) and 0.7 < value < 1.3  # n2's noise reads about 1
    rotated = 1000.0 * noisy @ random_rotation(1).T + 5.0
    assert noise_level.noise_channel(rotated, faces) == pytest.approx(value, rel=1e-6)
    # The caller's estimate is used as given, and the value is capped.
    assert noise_level.noise_channel(noisy, faces, sigma=0.0) == 0.0
    assert noise_level.noise_channel(noisy, faces, sigma=1e6) == noise_level.NOISE_CHANNEL_CAP


def test_a_patch_of_a_closed_mesh_is_not_taken_for_a_scan_s_terraces_when_told_its_mesh_is_closed():
    # A patch of a coarse clean box: every face has a coplanar neighbour (planar reads nothing),
    # its corners read as much smooth as a scan, and its cut outline is a border of its own.
    box = trimesh.creation.box().subdivide().subdivide().subdivide()
    ids = patches.training_patch(facet_graph.facet_graph(np.asarray(box.faces)), 400, np.random.default_rng(0))
    vertices, faces, _ = patches.submesh(np.asarray(box.vertices), np.asarray(box.faces), ids)
    assert mesh.border_faces(faces).any() and noise_level.planar_sigma(vertices, faces) == 0.0
    assert noise_level.noise_sigma(vertices, faces) > 0  # taken for terraces
    assert noise_level.noise_sigma(vertices, faces, open_mesh=False) == 0.0
    assert noise_level.noise_channel(vertices, faces, open_mesh=False) == 0.0
