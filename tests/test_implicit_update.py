"""The implicit vertex update (``jaxdenoise.implicit_update``, a paper extension): the limit where
it is the scan of eq. 6, fixed points, what it does to noise, and its implicit gradient."""

import jax
import jax.numpy as jnp
import numpy as np
import trimesh

from jaxdenoise import implicit_update, mesh, vertex_update

# One compiled solve per shape and setting (an eager solve compiles its every operation apart).
solve = jax.jit(implicit_update.implicit_update_padded, static_argnames=("strength", "maxiter", "tol"))
scan = jax.jit(vertex_update.update_vertices_padded, static_argnames=("iterations", "remat"))


def _grid(n=10):
    """A flat square of ``n x n`` vertices in z = 0 with z noise: ``(noisy, faces)``."""
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    vertices = np.stack([i.ravel() / (n - 1), j.ravel() / (n - 1), np.zeros(n * n)], axis=1)
    a, b = (x.ravel() for x in np.meshgrid(np.arange(n - 1), np.arange(n - 1), indexing="ij"))
    faces = np.concatenate([np.stack([a * n + b, (a + 1) * n + b, (a + 1) * n + b + 1], 1),
                            np.stack([a * n + b, (a + 1) * n + b + 1, a * n + b + 1], 1)])
    vertices[:, 2] = 0.01 * np.random.default_rng(0).normal(size=n * n)
    return vertices, faces


def _padded(vertices, faces, normals):
    padded_vertices, padded_faces, face_mask = vertex_update.pad_mesh(vertices, faces)
    padded_normals = np.zeros((padded_faces.shape[0], 3))
    padded_normals[: len(faces)] = normals
    return jnp.asarray(padded_vertices), jnp.asarray(padded_faces), jnp.asarray(padded_normals), jnp.asarray(face_mask)


def test_with_a_vanishing_proximal_weight_it_is_the_scan_run_to_convergence():
    # Eq. 6 keeps the valence-weighted mean of the positions along the normals, and run long
    # enough flattens a grid whose normals all point up; the implicit solve with no proximal
    # weight to speak of finds that same flat mesh, the closest to the input of all flat ones (the
    # same valence-weighted mean).
    noisy, faces = _grid()
    up = np.tile([0.0, 0.0, 1.0], (len(faces), 1))
    vertices, padded_faces, normals, face_mask = _padded(noisy, faces, up)
    n = len(noisy)
    scanned = np.asarray(scan(vertices, padded_faces, normals, face_mask, iterations=3000))[:n]
    implicit = np.asarray(solve(vertices, padded_faces, normals, face_mask, strength=1e-6, maxiter=2000, tol=1e-6))[:n]
    assert scanned[:, 2].std() < 1e-4 * noisy[:, 2].std() + 1e-7  # flat
    np.testing.assert_allclose(implicit[:, 2], scanned[:, 2], atol=2e-5)
    np.testing.assert_allclose(implicit[:, :2], noisy[:, :2], atol=1e-6)  # normals along z move z only
    # A real proximal weight keeps it nearer the input: flatter than the input, not flat.
    default = np.asarray(solve(vertices, padded_faces, normals, face_mask, strength=implicit_update.DEFAULT_STRENGTH,
                               maxiter=implicit_update.DEFAULT_MAXITER, tol=implicit_update.DEFAULT_TOL))[:n]
    assert 1e-3 * noisy[:, 2].std() < default[:, 2].std() < 0.5 * noisy[:, 2].std()


def _noisy_sphere_with_clean_normals(sigma=0.02, seed=0, subdivisions=2):
    sphere = trimesh.creation.icosphere(subdivisions)
    vertices, faces = np.asarray(sphere.vertices), np.asarray(sphere.faces)
    rng = np.random.default_rng(seed)
    noisy = vertices + sigma * rng.normal(size=vertices.shape)
    padded = _padded(noisy, faces, mesh.face_normals_and_areas(vertices, faces)[0])
    return (*padded, len(vertices), rng)


def test_a_clean_mesh_with_its_own_normals_is_a_fixed_point():
    sphere = trimesh.creation.icosphere(2)
    vertices, faces = np.asarray(sphere.vertices), np.asarray(sphere.faces)
    padded = _padded(vertices, faces, mesh.face_normals_and_areas(vertices, faces)[0])
    out = np.asarray(solve(*padded))
    np.testing.assert_allclose(out[: len(vertices)], vertices, atol=1e-5)
    assert float(implicit_update.energy(padded[0], padded[1], padded[2])) < 1e-10


def test_implicit_solve_flattens_the_noise_like_the_scan_and_leaves_padding_alone():
    vertices, faces, normals, face_mask, n, _ = _noisy_sphere_with_clean_normals()
    implicit = np.asarray(solve(vertices, faces, normals, face_mask))
    scanned = np.asarray(scan(vertices, faces, normals, face_mask, iterations=60))
    spread = lambda x: np.linalg.norm(x[:n], axis=1).std()  # noqa: E731 (0 on the clean sphere)
    assert spread(implicit) < 0.2 * spread(np.asarray(vertices)), (spread(implicit), spread(np.asarray(vertices)))
    assert abs(spread(implicit) - spread(scanned)) < 0.5 * spread(scanned)
    np.testing.assert_array_equal(implicit[n:], np.asarray(vertices)[n:])
    # The solve lowers the energy of eq. 5 (it trades it against staying near the input).
    assert float(implicit_update.energy(jnp.asarray(implicit), faces, normals)) < float(
        implicit_update.energy(vertices, faces, normals))


def test_implicit_solve_gradient_matches_finite_differences_in_float64():
    with jax.enable_x64(True):
        vertices, faces, normals, face_mask, n, rng = _noisy_sphere_with_clean_normals(subdivisions=1)
        vertices, normals = vertices.astype(jnp.float64), normals.astype(jnp.float64)
        weights = jnp.asarray(rng.normal(size=vertices.shape))

        # Every array an argument, as in a training step (jaxopt's implicit derivative does not
        # take arrays closed over under jit).
        def loss(nrm, x0, faces, face_mask, weights):
            x = implicit_update.implicit_update_padded(x0, faces, nrm, face_mask, maxiter=1000, tol=1e-12)
            return jnp.sum(weights * x)

        value = jax.jit(loss)
        data = (faces, face_mask, weights)
        g_normals, g_vertices = jax.jit(jax.grad(loss, argnums=(0, 1)))(normals, vertices, *data)
        for grad, arg in ((g_normals, 0), (g_vertices, 1)):
            assert float(jnp.abs(grad).max()) > 0
            direction = jnp.asarray(rng.normal(size=grad.shape))
            step = 1e-5
            plus = [normals, vertices]
            minus = [normals, vertices]
            plus[arg] = plus[arg] + step * direction
            minus[arg] = minus[arg] - step * direction
            numeric = (value(*plus, *data) - value(*minus, *data)) / (2 * step)
            np.testing.assert_allclose(float(jnp.sum(grad * direction)), float(numeric), rtol=1e-6)
