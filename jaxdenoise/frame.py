"""A canonical frame per (sub)mesh: the principal axes of the face barycentres.

The paper's network sees absolute coordinates and learns rotation invariance from a fresh random
rotation per training step, which is slow to learn on small budgets (experiments/FINDINGS.md).
Expressing the inputs in the principal-axis frame of the example and rotating the predicted
normals back makes the network rotation-equivariant by construction
(:attr:`jaxdenoise.unet.UNetConfig.frame`).

The frame: eigenvectors of the covariance of the barycentres, largest variance first; each
axis's sign makes the third moment of the coordinates along it non-negative, and the third axis
is the cross product of the first two, so the frame is a proper rotation. It is unique where the
three variances differ and the third moments are non-zero; for shapes with symmetric extents
(a sphere, a cube) it is arbitrary, which the random rotations of training cover.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

FRAMES = ("none", "principal_axes")

# The proper rotations that flip the signs of a frame's axes: the identity and the half turns
# about each axis. Applied to the principal axes (``sign @ axes``), they give every right-handed
# choice of the axes' signs, which the principal axes leave open.
AXIS_SIGNS = np.array([np.diag(signs) for signs in ((1, 1, 1), (1, -1, -1), (-1, 1, -1), (-1, -1, 1))],
                      dtype=np.float32)


def principal_axes(points: jnp.ndarray, mask: jnp.ndarray) -> jnp.ndarray:
    """``[3, 3]`` rotation whose rows are the principal axes of the rows of ``points [n, 3]``
    where ``mask [n]`` is True; coordinates in the frame are ``points @ axes.T``.

    The frame does not depend on translation; rotating the points by R gives ``axes @ R.T``
    (up to the degenerate cases of the module docstring). No gradient flows through it.
    """
    points = jax.lax.stop_gradient(points)
    weight = mask.astype(points.dtype)[:, None]
    count = jnp.maximum(jnp.sum(weight), 1.0)
    centred = (points - jnp.sum(weight * points, axis=0) / count) * weight
    covariance = centred.T @ centred / count
    _, vectors = jnp.linalg.eigh(covariance)  # ascending eigenvalues, vectors in columns
    axes = vectors[:, ::-1].T
    third_moment = jnp.sum((centred @ axes.T) ** 3, axis=0)
    axes = axes * jnp.where(third_moment < 0, -1.0, 1.0)[:, None]
    return jnp.stack([axes[0], axes[1], jnp.cross(axes[0], axes[1])])


def sign_flip_of(rotation: jnp.ndarray) -> jnp.ndarray:
    """One of :data:`AXIS_SIGNS`, picked by the signs of ``rotation[0, 0]`` and ``rotation[1, 1]``.

    For a uniformly random rotation the four are equally likely (flipping the signs of its rows
    by an element of AXIS_SIGNS is again uniform), and a network in the principal-axis frame
    never sees the rotation itself, so training can draw a random sign choice of its frame from
    the step's rotation, with no random state of its own (a resumed run draws the same)."""
    index = (rotation[0, 0] < 0).astype(jnp.int32) + 2 * (rotation[1, 1] < 0).astype(jnp.int32)
    return jnp.asarray(AXIS_SIGNS)[index]


def to_frame(features: jnp.ndarray, axes: jnp.ndarray) -> jnp.ndarray:
    """Normal (columns 0-2) and barycentre (3-5) of ``[n, >=6]`` features in the frame ``axes``;
    any columns after those pass through."""
    return jnp.concatenate([features[:, 0:3] @ axes.T, features[:, 3:6] @ axes.T, features[:, 6:]], axis=1)


def from_frame(vectors: jnp.ndarray, axes: jnp.ndarray) -> jnp.ndarray:
    """``[n, 3]`` vectors given in the frame ``axes`` back in the input's coordinates."""
    return vectors @ axes
