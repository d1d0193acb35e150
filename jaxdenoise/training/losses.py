"""Losses, optimiser and jitted train steps.

Registered data (paper 6.2, ``loss="angle"``): each step rotates an example's features and
targets by a fresh uniform rotation (inside jit), runs the network on sampled rows and takes the
mean angle in degrees (an L1 loss). Unregistered data (paper 6.4, ``loss="chamfer"``; with the
multi-scale heads and update of 6.5, ``loss="chamfer_multiscale"``): the network's normals move
the noisy vertices (eq. 6, or eq. 9-10) and the loss is the Chamfer distance (eq. 7-8,
:mod:`jaxdenoise.chamfer`) to the clean points, back-propagated through the vertex update.
"""

from __future__ import annotations

import functools
from functools import partial
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np
import optax

from jaxdenoise import chamfer, implicit_update, unet
from jaxdenoise import frame as frames
from jaxdenoise.training import graft
from jaxdenoise.training.config import TrainConfig
from jaxdenoise.training.examples import Example, Unregistered


def angle_degrees(a: jnp.ndarray, b: jnp.ndarray) -> jnp.ndarray:
    """``[n]`` angle in degrees between rows of ``[n, 3]`` arrays, with a finite gradient everywhere.

    ``atan2(|a x b|, a . b)`` is accurate near 0 and 180 degrees, where ``acos`` of a rounded
    cosine is not and its gradient blows up; the tiny floor under the norm (an angle of 1e-6
    radians) keeps the gradient finite at identical normals.
    """
    cross = jnp.cross(a, b)
    sine = jnp.sqrt(jnp.sum(cross * cross, axis=-1) + 1e-12)
    cosine = jnp.sum(a * b, axis=-1)
    return jnp.degrees(jnp.arctan2(sine, cosine))


def rotate_features(features: jnp.ndarray, rotation: jnp.ndarray) -> jnp.ndarray:
    """Rotates the normal (columns 0-2) and barycentre (3-5) of ``[n, >=6]`` features by ``[3, 3]``."""
    return frames.to_frame(features, rotation)


def loss_fn(params, features, hierarchy, rotation, rows, targets, weights, network: unet.UNetConfig,
            sign_flips: bool = False):
    """Weighted mean angle (degrees) on the sampled ``rows [k]`` between the network's normals
    for the rotated input and the rotated ``targets [k, 3]``; ``weights [k]`` are 0 on filler rows.
    With ``sign_flips``, the network works in a sign choice of its axes drawn from ``rotation``
    (:attr:`TrainConfig.frame_sign_flips`)."""
    flip = frames.sign_flip_of(rotation) if sign_flips else None
    predicted = unet.apply(params, rotate_features(features, rotation), hierarchy, network,
                           rows=rows, frame_rotation=flip)
    angles = angle_degrees(predicted, targets @ rotation.T)
    return jnp.sum(weights * angles) / jnp.maximum(jnp.sum(weights), 1.0)


def chamfer_loss_fn(params, features, hierarchy, rotation, data: Unregistered, seed, network: unet.UNetConfig,
                    loss: str, samples: int, iterations: int, multiscale_iterations: tuple[int, ...],
                    solver: str = "scan", strength: float = implicit_update.DEFAULT_STRENGTH):
    """The Chamfer distance (eq. 7-8, units of the bounding-box diagonal) between the mesh that the
    vertex update builds from the network's normals and the clean points, all rotated by ``rotation``.

    ``data`` holds JAX arrays of :class:`Unregistered`; ``seed`` (a uint32 scalar) draws
    ``samples`` queries per side, None uses every vertex and point (validation). ``loss`` is
    ``"chamfer"`` (eq. 6, ``iterations`` steps, the finest head) or ``"chamfer_multiscale"``
    (eq. 9-10, ``multiscale_iterations`` coarsest first, every head).
    """
    predicted = unet.apply(params, rotate_features(features, rotation), hierarchy, network)
    vertices = data.vertices @ rotation.T
    points = data.target_points @ rotation.T
    key = None if seed is None else jax.random.key(seed)
    common = dict(key=key, n_samples=samples)
    if loss == "chamfer_multiscale":
        return chamfer.multiscale_unregistered_loss(
            predicted, hierarchy.clusters, vertices, data.faces, data.face_mask, points, data.target_mask,
            iterations=multiscale_iterations, **common)
    normals = predicted[0] if network.multi_scale else predicted
    return chamfer.unregistered_loss(normals, vertices, data.faces, data.face_mask, points, data.target_mask,
                                     iterations=iterations, solver=solver, strength=strength, **common)


def _chamfer_options(config: TrainConfig) -> dict:
    """The static arguments of :func:`chamfer_loss_fn` that ``config`` decides."""
    return dict(network=config.network, loss=config.loss, samples=config.chamfer_samples,
                iterations=config.vertex_iterations, multiscale_iterations=tuple(config.multiscale_iterations),
                solver=config.vertex_solver, strength=config.implicit_strength)


def make_optimizer(config: TrainConfig) -> optax.GradientTransformation:
    """Adam at ``config.learning_rate``, constant or decayed (``config.schedule``); the step count
    of the schedule lives in the optimiser state, so a resumed run continues it exactly. With
    ``config.new_weights_rate``, Adam's updates of the weights ``init_from`` did not supply are
    that many times larger."""
    return _optimizer_of_key(_schedule_key(config))


def train_step_for(config: TrainConfig) -> Callable:
    """The jitted step of ``config``'s optimiser, network and loss, shared by every run with the
    same ones, so that runs in one process (a resumed run, the tests) reuse its compiled programs.
    Its arguments after ``(params, opt_state)`` are those of :func:`step_arguments`."""
    if config.unregistered:
        return _cached_chamfer_step(_schedule_key(config), **_chamfer_options(config))
    return _cached_step(_schedule_key(config), config.network, config.frame_sign_flips)


def _schedule_key(config: TrainConfig) -> tuple:
    updates = max(1, config.steps // config.accumulate)
    graft_key = None if config.new_weights_rate == 1.0 else (config.init_from, config.new_weights_rate, config.network)
    return (config.learning_rate, config.schedule, updates if config.schedule != "constant" else None,
            config.final_learning_rate_fraction, config.accumulate, graft_key)


def _optimizer_of_key(key: tuple) -> optax.GradientTransformation:
    learning_rate, schedule, updates, fraction, accumulate, graft_key = key
    if schedule == "constant":
        adam = optax.adam(learning_rate)
    else:
        adam = optax.adam(optax.cosine_decay_schedule(learning_rate, updates, alpha=fraction))
    if graft_key is not None:
        init_from, rate, network = graft_key
        adam = optax.chain(adam, scale_new_weights(graft.supplied_mask(init_from, network), rate))
    # MultiSteps averages the gradients of `accumulate` calls and applies one update on the last.
    return adam if accumulate == 1 else optax.MultiSteps(adam, every_k_schedule=accumulate)


def scale_new_weights(supplied: dict, rate: float) -> optax.GradientTransformation:
    """Multiplies each update by ``rate`` where ``supplied`` is 0 (a new weight), by 1 elsewhere."""
    factors = jax.tree_util.tree_map(lambda m: jnp.asarray(m + rate * (1.0 - m), jnp.float32), supplied)

    def update(updates, state, params=None):
        return jax.tree_util.tree_map(lambda u, f: u * f, updates, factors), state

    return optax.GradientTransformation(lambda params: optax.EmptyState(), update)


@functools.lru_cache(maxsize=8)
def _cached_chamfer_step(schedule: tuple, **options) -> Callable:
    return make_chamfer_train_step(_optimizer_of_key(schedule), **options)


@functools.lru_cache(maxsize=8)
def _cached_step(schedule: tuple, network: unet.UNetConfig, sign_flips: bool = False) -> Callable:
    return make_train_step(_optimizer_of_key(schedule), network, sign_flips)


def make_train_step(optimizer: optax.GradientTransformation, network: unet.UNetConfig,
                    sign_flips: bool = False) -> Callable:
    """A jitted ``(params, opt_state, features, hierarchy, rotation, rows, targets, weights) ->
    (params, opt_state, loss)``. It compiles once per padded signature (see :attr:`Example.signature`).
    ``sign_flips``: :attr:`TrainConfig.frame_sign_flips`."""
    if network.multi_scale:
        raise NotImplementedError("training the multi-scale heads is not implemented yet")

    @jax.jit
    def step(params, opt_state, features, hierarchy, rotation, rows, targets, weights):
        loss, grads = jax.value_and_grad(loss_fn)(params, features, hierarchy, rotation, rows, targets, weights, network,
                                                  sign_flips)
        updates, opt_state = optimizer.update(grads, opt_state, params)
        return optax.apply_updates(params, updates), opt_state, loss

    return step


def make_chamfer_train_step(optimizer: optax.GradientTransformation, **options) -> Callable:
    """A jitted ``(params, opt_state, features, hierarchy, rotation, data, seed) -> (params,
    opt_state, loss)`` on :func:`chamfer_loss_fn` with ``options`` (its static arguments). It
    compiles once per padded signature (see :attr:`Example.signature`)."""

    @jax.jit
    def step(params, opt_state, features, hierarchy, rotation, data, seed):
        loss, grads = jax.value_and_grad(chamfer_loss_fn)(params, features, hierarchy, rotation, data, seed, **options)
        updates, opt_state = optimizer.update(grads, opt_state, params)
        return optax.apply_updates(params, updates), opt_state, loss

    return step


def step_arguments(example: Example, config: TrainConfig, rng: np.random.Generator) -> tuple:
    """The arguments of a step after ``(params, opt_state)``, drawing from ``rng`` a rotation,
    then the sampled rows (angle loss) or the seed of the Chamfer queries."""
    features, rotation = jnp.asarray(example.features), jnp.asarray(random_rotation(rng).astype(np.float32))
    if not config.unregistered:
        rows, weights = sample_loss_rows(example, config, rng)
        return (features, example.hierarchy, rotation, jnp.asarray(rows), jnp.asarray(example.targets[rows]),
                jnp.asarray(weights))
    seed = jnp.asarray(rng.integers(2**32, dtype=np.uint32))
    return features, example.hierarchy, rotation, device_arrays(example.unregistered), seed


def device_arrays(data: Unregistered) -> Unregistered:
    """The arrays of :class:`Unregistered` as JAX arrays."""
    return Unregistered(*(jnp.asarray(a) for a in data))


@partial(jax.jit, static_argnames=("network", "loss", "samples", "iterations", "multiscale_iterations", "solver",
                                   "strength"))
def _chamfer_eval(params, features, hierarchy, data, **options):
    return chamfer_loss_fn(params, features, hierarchy, jnp.eye(3, dtype=features.dtype), data, None, **options)


def example_chamfer(params, example: Example, config: TrainConfig) -> float:
    """The Chamfer loss of an unrotated example with every vertex and point (no sampling)."""
    return float(_chamfer_eval(params, jnp.asarray(example.features), example.hierarchy,
                               device_arrays(example.unregistered), **_chamfer_options(config)))


# Chamfer losses are shown in thousandths of the bounding-box diagonal, angles in degrees.
def loss_unit(config: TrainConfig) -> tuple[str, float]:
    """``(unit, factor)``: how progress lines show ``config``'s loss."""
    return ("e-3 diag", 1e3) if config.unregistered else ("deg", 1.0)


@partial(jax.jit, static_argnames="network")
def predict_padded(params, features, hierarchy, network):
    """:func:`jaxdenoise.unet.apply` on a padded example, jitted per network."""
    return unet.apply(params, features, hierarchy, network)


def example_error(params, example: Example, network: unet.UNetConfig) -> float:
    """Mean angle in degrees over every valid face of an unrotated example."""
    out = predict_padded(params, jnp.asarray(example.features), example.hierarchy, network)
    rows = example.valid
    angles = angle_degrees(out[rows], jnp.asarray(example.targets[rows]))
    return float(jnp.mean(angles))


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """A ``[3, 3]`` rotation drawn uniformly (a normalised Gaussian quaternion)."""
    w, x, y, z = (q := rng.normal(size=4)) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def sample_rows(valid: np.ndarray, k: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``(rows [k] int32, weights [k] float32)``: ``k`` distinct valid rows, or all of them padded
    with weight-0 copies of the first when there are fewer."""
    if valid.size >= k:
        return np.sort(rng.choice(valid, size=k, replace=False)).astype(np.int32), np.ones(k, np.float32)
    rows = np.full(k, valid[0] if valid.size else 0, dtype=np.int32)
    rows[: valid.size] = valid
    weights = np.zeros(k, np.float32)
    weights[: valid.size] = 1.0
    return rows, weights


def sample_loss_rows(example: Example, config: TrainConfig, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """The ``config.sampled_faces`` rows of a step's loss: uniform over the valid rows, or with
    ``config.sharp_fraction`` of them drawn among the sharp ones (again if there are too few)."""
    k = config.sampled_faces
    sharp = example.valid[example.crease[example.valid] > config.sharp_angle] if config.sharp_fraction > 0 else ()
    k_sharp = int(round(config.sharp_fraction * k)) if len(sharp) else 0
    if k_sharp == 0:
        return sample_rows(example.valid, k, rng)
    rows_sharp = rng.choice(sharp, size=k_sharp, replace=len(sharp) < k_sharp).astype(np.int32)
    rows, weights = sample_rows(example.valid, k - k_sharp, rng)
    return np.concatenate([rows_sharp, rows]), np.concatenate([np.ones(k_sharp, np.float32), weights])
