"""Starting a network from a saved one it extends: the saved parameters where they fit, zeros for
the weights of what the saved network lacked, so training starts from exactly its output.

    initial_params(path, template)   the parameters a fine-tuning run starts from
    supplied_mask(path, network)     where those came from the file (1) or are new (0)

What a network may add to the saved one: layers (the extra heads of a multi-scale network, edge
weights of ``UNetConfig.edge_inputs``: fresh values, zero where their init is), input rows of a
head's hidden layer (``head_sees_normal``), blend bases (``blend_bilateral``), input columns of the
first convolution (``border_channel``, ``noise_channel``). The mask lets a short stage give what it
added a learning rate of its own (``TrainConfig.new_weights_rate``): at a rate chosen to keep the
rest, new weights started at zero barely move.
"""

from __future__ import annotations

import os
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from flax import serialization

from jaxdenoise import unet


def _saved_params(path: str | os.PathLike) -> dict:
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"init_from: no file at {path}")
    payload = serialization.msgpack_restore(path.read_bytes())
    if not isinstance(payload, dict) or "params" not in payload:
        raise ValueError(f"init_from: {path} is neither a checkpoint nor a model file")
    return payload["params"]


def _merge(fresh, saved, where: str, path) -> tuple:
    """``(value, supplied)`` of one leaf: the saved values widened with zeros, and a float32 mask of
    the same shape, 1 where the value came from the file."""
    fresh_shape, saved_shape = tuple(np.shape(fresh)), tuple(np.shape(saved))
    saved = np.asarray(saved, np.float32)
    axis = None
    if _widened_head_input(where, saved_shape, fresh_shape):
        axis = 0
    elif (first := _widened_first_input(where, saved_shape, fresh_shape)) is not None:
        axis = first
    elif _widened_blend(where, saved_shape, fresh_shape):
        axis = len(fresh_shape) - 1
    elif saved_shape != fresh_shape:
        raise ValueError(f"init_from: {path} has {where} of shape {saved_shape}, the network needs {fresh_shape}")
    if axis is None:
        return saved, np.ones(fresh_shape, np.float32)
    extra = list(fresh_shape)
    extra[axis] -= saved_shape[axis]
    value = np.concatenate([saved, np.zeros(extra, np.float32)], axis=axis)
    supplied = np.concatenate([np.ones(saved_shape, np.float32), np.zeros(extra, np.float32)], axis=axis)
    return value, supplied


def _merged(path, template: dict) -> tuple[dict, dict]:
    saved_params = _saved_params(path)

    def walk(fresh, saved, where):
        if not isinstance(fresh, dict):
            return _merge(fresh, saved, where, path)
        values, masks = {}, {}
        for k, v in fresh.items():
            if k in saved:
                values[k], masks[k] = walk(v, saved[k], f"{where}/{k}")
            else:  # a layer the file lacks keeps its fresh values
                values[k] = v
                masks[k] = jax.tree_util.tree_map(lambda a: np.zeros(np.shape(a), np.float32), v)
        return values, masks

    return walk(template, saved_params, "params")


def initial_params(path: str | os.PathLike, template: dict) -> dict:
    """The parameters of a checkpoint or model file, checked against ``template``'s shapes (the
    module docstring says what ``template`` may add; anything else of another shape is refused)."""
    values, _ = _merged(path, template)
    return jax.tree_util.tree_map(jnp.asarray, values)


def supplied_mask(path: str | os.PathLike, network: unet.UNetConfig) -> dict:
    """A float32 tree shaped as ``network``'s parameters: 1 where :func:`initial_params` takes the
    value from the file at ``path``, 0 where it is new."""
    template = jax.eval_shape(lambda: unet.init_params(jax.random.key(0), network))
    return _merged(path, template)[1]


def _widened_first_input(where: str, saved: tuple, fresh: tuple) -> int | None:
    """The input axis of the first convolution's ``W [M, D, E]``, ``u`` or ``v [D, M]`` where it
    gained inputs (appended columns of the features, such as the border channel), all else
    equal; else None. Zero weights there leave the outputs and the assignment logits as they were."""
    axis = {"params/down0/W": 1, "params/down0/u": 0, "params/down0/v": 0}.get(where)
    if axis is None or len(saved) != len(fresh) or saved[axis] >= fresh[axis]:
        return None
    others_equal = all(a == b for i, (a, b) in enumerate(zip(saved, fresh)) if i != axis)
    return axis if others_equal else None


def _widened_blend(where: str, saved: tuple, fresh: tuple) -> bool:
    """Whether the head's blend layer gained bases (``UNetConfig.blend_bilateral`` appends them)."""
    return ("/blend/" in where and len(saved) == len(fresh) and saved[:-1] == fresh[:-1]
            and saved[-1] < fresh[-1])


def _widened_head_input(where: str, saved: tuple, fresh: tuple) -> bool:
    """Whether a head's hidden weights gained input rows (appended inputs), all else equal."""
    return (where.endswith("/hidden/w") and "/head" in where and len(saved) == len(fresh) == 2
            and saved[1] == fresh[1] and saved[0] < fresh[0])
