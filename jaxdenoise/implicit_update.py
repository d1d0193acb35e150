"""Vertex positions as the solution of a linear system, differentiated implicitly (jaxopt).

The paper's vertex update runs 60 gradient-like steps of eq. 6 on the energy of eq. 5,

    E(x, n) = sum_k sum_{(i,j) in dF_k} (n_k . (x_j - x_i))^2  =  3 sum_k sum_{i in k} (n_k . (x_i - c_k))^2,

and backpropagating through them (:mod:`jaxdenoise.chamfer`) stores or recomputes all 60. E alone
has no unique minimiser (any mesh squashed flat along every normal, a single point included,
has E = 0): stopping after 60 steps from the noisy positions is what keeps the result near the
input. This module makes that explicit with a proximal term,

    x*(n) = argmin_x  E(x, n) + strength * sum_i |F_v(i)| |x_i - x0_i|^2,

a positive definite quadratic, solved by preconditioned conjugate gradients. Its gradient with
respect to the normals (and to x0) comes from the implicit function theorem
(:func:`jaxopt.implicit_diff.custom_root`): one more linear solve in the backward pass, whatever
the number of forward iterations, and nothing stored per iteration. ``strength`` plays the part
of the iteration count: a step of eq. 6 damps a mode of (valence-scaled) stiffness mu by about
(1 - mu) and 60 of them leave the modes below mu ~ 1/60 nearly untouched, which the proximal
term does for mu below about 2 * strength; hence the default 1/120.
``python -m benchmarks.bench_unregistered_step`` compares the two for time and memory.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
from jaxopt import implicit_diff, linear_solve

from jaxdenoise.vertex_update import face_means, inverse_valence

DEFAULT_STRENGTH = 1.0 / 120.0
DEFAULT_MAXITER = 200
DEFAULT_TOL = 1e-6


def energy(x: jnp.ndarray, faces: jnp.ndarray, normals: jnp.ndarray) -> jnp.ndarray:
    """Eq. 5 on padded arrays (``normals`` zero on padding faces, so they add nothing)."""
    offsets = x[faces] - face_means(x, faces)[:, None, :]  # [F, 3 corners, 3]
    along = jnp.einsum("fcd,fd->fc", offsets, normals)
    return 3.0 * jnp.sum(along * along)


def _objective_gradient(x, normals, x0, faces, valence, strength):
    """The optimality condition: the gradient of E + strength * sum_i valence_i |x_i - x0_i|^2."""
    return jax.grad(energy)(x, faces, normals) + 2.0 * strength * valence[:, None] * (x - x0)


def implicit_update_padded(
    vertices: jnp.ndarray,
    faces: jnp.ndarray,
    normals: jnp.ndarray,
    face_mask: jnp.ndarray,
    strength: float = DEFAULT_STRENGTH,
    maxiter: int = DEFAULT_MAXITER,
    tol: float = DEFAULT_TOL,
) -> jnp.ndarray:
    """``x*(normals)`` for a padded mesh (as :func:`jaxdenoise.vertex_update.update_vertices_padded`).

    Differentiable in ``normals`` and ``vertices`` by implicit differentiation. Vertices of no
    real face (padding included) stay where they are. Jit with ``strength``, ``maxiter`` and
    ``tol`` static.
    """
    normals = jnp.where(face_mask[:, None], normals, 0.0).astype(vertices.dtype)
    inv_valence = inverse_valence(faces, face_mask, vertices.shape[0], vertices.dtype)
    # The proximal weight of each vertex is its valence; a vertex of no real face gets a
    # coefficient of 1 (2 * strength * weight), which pins it at x0.
    weight = jnp.where(inv_valence > 0, 1.0 / jnp.where(inv_valence > 0, inv_valence, 1.0), 1.0 / (2.0 * strength))
    optimality = partial(_objective_gradient, faces=faces, valence=weight, strength=strength)

    # Jacobi-like preconditioner: the Hessian's diagonal grows with the valence.
    precondition = lambda v: v / weight[:, None]  # noqa: E731

    def backward_solve(matvec, b, **_):
        return linear_solve.solve_cg(matvec, b, maxiter=maxiter, tol=tol, M=precondition)

    @implicit_diff.custom_root(optimality, solve=backward_solve)
    def solve(init, normals, x0):
        # The objective is quadratic: its gradient is H x - b, with b = -gradient(0).
        b = -optimality(jnp.zeros_like(x0), normals, x0)
        matvec = lambda v: optimality(v, normals, x0) + b  # noqa: E731
        # Displacements are small against positions: solve for u = x - x0 (better conditioned in float32).
        u = linear_solve.solve_cg(matvec, b - matvec(init), init=jnp.zeros_like(init), maxiter=maxiter, tol=tol,
                                  M=precondition)
        return init + u

    return solve(jax.lax.stop_gradient(vertices), normals, vertices)
