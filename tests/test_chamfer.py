"""The unregistered loss (paper 6.4, eq. 7-8): analytic values, masks, sampling, chunking, gradients."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import trimesh

from jaxdenoise import chamfer
from jaxdenoise import vertex_update as vu
from jaxdenoise.mesh import face_normals_and_areas, prepare


def _cube_grid(n=4, spacing=1.0):
    """``[n^3, 3]`` points of a cubic lattice: every point's nearest neighbours are 1 spacing away."""
    axis = np.arange(n) * spacing
    return np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3)


def _all(n):
    return jnp.ones(n, dtype=bool)


def _pad(points, n_pad, fill):
    """Pads with far-away garbage rows (masked out), so that a leak would change the value."""
    out = np.full((n_pad, 3), fill, dtype=points.dtype)
    out[: len(points)] = points
    return jnp.asarray(out), jnp.asarray(np.arange(n_pad) < len(points))


def test_a_set_against_itself_is_zero_with_finite_gradient():
    points = jnp.asarray(_cube_grid(), dtype=jnp.float32)
    mask = _all(points.shape[0])
    accuracy, completeness = chamfer.chamfer_terms(points, mask, points, mask, n_samples=None)
    assert float(accuracy) == 0.0 and float(completeness) == 0.0
    grad = jax.grad(lambda p: chamfer.chamfer_loss(p, mask, points, mask, n_samples=None))(points)
    assert np.isfinite(np.asarray(grad)).all()


@pytest.mark.parametrize("axis", [0, 2])
def test_a_known_shift_gives_d_per_side(axis):
    d = 0.3  # under half the spacing: each point's nearest neighbour is its own shifted copy
    target = _cube_grid()
    points = target.copy()
    points[:, axis] += d
    args = (jnp.asarray(points), _all(len(points)), jnp.asarray(target), _all(len(target)))
    accuracy, completeness = chamfer.chamfer_terms(*args, n_samples=None)
    np.testing.assert_allclose([float(accuracy), float(completeness)], [d, d], rtol=1e-5)
    np.testing.assert_allclose(float(chamfer.chamfer_loss(*args, n_samples=None)), 2 * d, rtol=1e-5)


def test_symmetric():
    rng = np.random.default_rng(0)
    a, b = jnp.asarray(rng.normal(size=(40, 3))), jnp.asarray(rng.normal(size=(25, 3)))
    ab = chamfer.chamfer_terms(a, _all(40), b, _all(25), n_samples=None)
    ba = chamfer.chamfer_terms(b, _all(25), a, _all(40), n_samples=None)
    np.testing.assert_allclose(ab, ba[::-1], rtol=1e-6)


def test_padding_does_not_change_the_value():
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=(50, 3)).astype(np.float32), rng.normal(size=(30, 3)).astype(np.float32)
    terms = jax.jit(chamfer.chamfer_terms, static_argnames="n_samples")
    plain = terms(jnp.asarray(a), _all(50), jnp.asarray(b), _all(30), n_samples=None)
    # Garbage near the real points, and far away: either would change a leaky result.
    for fill in (0.0, 1e3):
        a_pad, a_mask = _pad(a, 64, fill)
        b_pad, b_mask = _pad(b, 45, fill)
        padded = terms(a_pad, a_mask, b_pad, b_mask, n_samples=None)
        np.testing.assert_allclose(padded, plain, rtol=1e-6)
        # More samples than real rows: every real row is drawn, the fillers count for nothing.
        sampled = terms(a_pad, a_mask, b_pad, b_mask, key=jax.random.PRNGKey(0), n_samples=60)
        np.testing.assert_allclose(sampled, plain, rtol=1e-6)


def test_sampling_draws_distinct_real_rows_jitted():
    mask = jnp.asarray(np.random.default_rng(2).random(300) < 0.5)
    draw = jax.jit(chamfer.sample_rows, static_argnums=2)
    rows, valid = draw(jax.random.PRNGKey(3), mask, 100)
    rows = np.asarray(rows)
    assert rows.shape == (100,) and np.asarray(valid).all()
    assert len(set(rows.tolist())) == 100 and np.asarray(mask)[rows].all()
    other, _ = draw(jax.random.PRNGKey(4), mask, 100)
    assert set(np.asarray(other).tolist()) != set(rows.tolist())


def test_chunked_and_unchunked_nearest_neighbours_agree():
    rng = np.random.default_rng(5)
    queries, targets = jnp.asarray(rng.normal(size=(101, 3))), jnp.asarray(rng.normal(size=(77, 3)))
    target_mask = jnp.asarray(rng.random(77) < 0.7)
    whole = chamfer.nearest_indices(queries, targets, target_mask, chunk_size=None)
    chunked = jax.jit(chamfer.nearest_indices, static_argnums=3)(queries, targets, target_mask, 16)
    np.testing.assert_array_equal(whole, chunked)
    brute = np.linalg.norm(np.asarray(queries)[:, None] - np.asarray(targets)[None], axis=-1)
    brute[:, ~np.asarray(target_mask)] = np.inf
    np.testing.assert_array_equal(whole, brute.argmin(axis=1))


def _noisy_icosphere():
    """A prepared icosphere(1) with noise well under its edge length, its clean vertices and normals."""
    prepared = prepare(trimesh.creation.icosphere(subdivisions=1))
    clean, faces = prepared.vertices, prepared.faces
    noisy = clean + np.random.default_rng(7).normal(0.0, 0.01, size=clean.shape)
    return noisy, faces, clean, face_normals_and_areas(clean, faces)[0]


def test_gradient_through_vertex_update_matches_finite_differences_in_float64():
    with jax.enable_x64(True):
        noisy, faces, clean, normals = _noisy_icosphere()
        vertices, padded_faces, face_mask = vu.pad_mesh(noisy, faces)
        n_pad = padded_faces.shape[0]
        rng = np.random.default_rng(8)
        # Start from perturbed normals, so that the loss is far from its minimum.
        normals = normals + 0.05 * rng.normal(size=normals.shape)
        normals = np.concatenate([normals, np.zeros((n_pad - len(faces), 3))])
        target, target_mask = _pad(clean, 48, 0.0)
        key = jax.random.PRNGKey(0)

        @jax.jit
        def loss(n):
            return chamfer.unregistered_loss(
                n, jnp.asarray(vertices), jnp.asarray(padded_faces), jnp.asarray(face_mask), target, target_mask,
                key=key, n_samples=30, iterations=60, remat=True, chunk_size=16,
            )

        n0 = jnp.asarray(normals)
        assert n0.dtype == jnp.float64
        value, grad = jax.value_and_grad(loss)(n0)
        assert np.isfinite(float(value)) and np.isfinite(np.asarray(grad)).all()
        np.testing.assert_array_equal(np.asarray(grad)[len(faces):], 0.0)  # padding faces
        h = 1e-6
        for _ in range(3):
            direction = rng.normal(size=normals.shape)
            direction[len(faces):] = 0.0
            direction = jnp.asarray(direction / np.linalg.norm(direction))
            numeric = (float(loss(n0 + h * direction)) - float(loss(n0 - h * direction))) / (2 * h)
            analytic = float(jnp.vdot(grad, direction))
            np.testing.assert_allclose(analytic, numeric, rtol=1e-5, atol=1e-9)


def test_clean_normals_give_a_lower_loss_than_noisy_ones():
    noisy, faces, clean, clean_normals = _noisy_icosphere()
    vertices, padded_faces, face_mask = vu.pad_mesh(noisy, faces)
    n_pad = padded_faces.shape[0]
    pad = lambda n: jnp.asarray(np.concatenate([n, np.zeros((n_pad - len(faces), 3))]), dtype=jnp.float32)
    args = (jnp.asarray(vertices, dtype=jnp.float32), jnp.asarray(padded_faces), jnp.asarray(face_mask),
            jnp.asarray(clean, dtype=jnp.float32), _all(len(clean)))
    loss = jax.jit(lambda n: chamfer.unregistered_loss(n, *args, n_samples=None))
    with_clean = loss(pad(clean_normals))
    with_noisy = loss(pad(face_normals_and_areas(noisy, faces)[0]))
    assert float(with_clean) < float(with_noisy)


def test_multiscale_loss_reduces_to_single_scale_and_reaches_coarse_normals():
    from jaxdenoise import coarsening, graph

    noisy, faces, clean, normals = _noisy_icosphere()
    h = coarsening.mesh_hierarchy(noisy, faces)
    padded = graph.pad_hierarchy(h.graphs, h.clusters)
    n_pad = padded.graphs[0].node_mask.shape[0]
    vertices, padded_faces, face_mask = vu.pad_mesh(noisy, faces, n_face_pad=n_pad)
    rng = np.random.default_rng(9)
    per_level = [jnp.asarray(graph.pad_rows(normals, n_pad), dtype=jnp.float32)] + [
        jnp.asarray(rng.normal(size=(g.node_mask.shape[0], 3)), dtype=jnp.float32) for g in padded.graphs[1:]
    ]
    clusters = [jnp.asarray(c) for c in padded.clusters]
    mesh_args = (jnp.asarray(vertices, dtype=jnp.float32), jnp.asarray(padded_faces), jnp.asarray(face_mask),
                 jnp.asarray(clean, dtype=jnp.float32), _all(len(clean)))
    single = jax.jit(lambda n: chamfer.unregistered_loss(n, *mesh_args, n_samples=None, iterations=10))
    multi = jax.jit(lambda n: chamfer.multiscale_unregistered_loss(n, clusters, *mesh_args, n_samples=None,
                                                                 iterations=(0, 0, 10)))
    np.testing.assert_allclose(float(multi(per_level)), float(single(per_level[0])), rtol=1e-6)
    loss = lambda n: chamfer.multiscale_unregistered_loss(n, clusters, *mesh_args, iterations=(3, 3, 3))  # noqa: E731
    grads = jax.jit(jax.grad(loss))(per_level)
    for level, g in enumerate(grads):
        assert np.isfinite(np.asarray(g)).all() and float(jnp.abs(g).max()) > 0, level
