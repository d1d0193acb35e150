"""Checkpoints: the whole state of a run (parameters, optimiser state, step, random state,
history, config) in one msgpack file, so that a run resumes exactly; model files are
:mod:`jaxdenoise.weights`."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import serialization

from jaxdenoise import unet, weights
from jaxdenoise.training.config import TrainConfig, config_to_dict
from jaxdenoise.training.losses import make_optimizer


@dataclass
class TrainState:
    """What a checkpoint holds: ``step`` steps are done; ``rng`` draws the next step's randomness."""

    params: dict
    opt_state: optax.OptState
    step: int
    rng: np.random.Generator
    history: list = field(default_factory=list)  # {"step", "loss", "validation"?, "seconds"} rows


def init_state(config: TrainConfig, optimizer: optax.GradientTransformation | None = None) -> TrainState:
    optimizer = make_optimizer(config) if optimizer is None else optimizer
    params = unet.init_params(jax.random.key(config.seed), config.network)
    return TrainState(params, optimizer.init(params), 0, np.random.default_rng([config.steps_seed, 5]))


def _write_atomic(path: Path, data: bytes) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)  # a run killed mid-write leaves the previous checkpoint intact
    return path


def save_checkpoint(path: str | os.PathLike, state: TrainState, config: TrainConfig) -> Path:
    """Writes params, optimiser state, step, generator state, history and config as msgpack."""
    payload = {
        "params": serialization.to_state_dict(jax.device_get(state.params)),
        "opt_state": serialization.to_state_dict(jax.device_get(state.opt_state)),
        "step": state.step,
        # The generator state holds 128-bit integers, which msgpack cannot: JSON text keeps them.
        "rng": json.dumps(state.rng.bit_generator.state),
        "history": json.dumps(state.history),
        "config": json.dumps(config_to_dict(config)),
    }
    return _write_atomic(Path(path), serialization.msgpack_serialize(payload))


def load_checkpoint(path: str | os.PathLike, template: TrainState) -> tuple[TrainState, dict]:
    """``(state, config dict)`` from :func:`save_checkpoint`; ``template`` (:func:`init_state` of
    the same config) gives the optimiser state's structure."""
    payload = serialization.msgpack_restore(Path(path).read_bytes())
    params = jax.tree_util.tree_map(jnp.asarray, serialization.from_state_dict(template.params, payload["params"]))
    opt_state = serialization.from_state_dict(template.opt_state, payload["opt_state"])
    opt_state = jax.tree_util.tree_map(jnp.asarray, opt_state)
    rng = np.random.Generator(np.random.PCG64())
    rng.bit_generator.state = json.loads(payload["rng"])
    state = TrainState(params, opt_state, int(payload["step"]), rng, json.loads(payload["history"]))
    return state, json.loads(payload["config"])


class SavedRun(NamedTuple):
    """What a checkpoint says of its run, without the optimiser state (:func:`saved_run`)."""

    params: dict
    network: unet.UNetConfig
    step: int
    config: dict
    history: list


def saved_run(payload: dict, source: str = "checkpoint") -> SavedRun:
    """The parameters, network configuration, step, run configuration and history of a restored
    checkpoint payload (``flax.serialization.msgpack_restore`` of a :func:`save_checkpoint` file)."""
    config = json.loads(payload["config"])
    network = unet.UNetConfig.from_dict(config["network"], source)
    return SavedRun(payload["params"], network, int(payload["step"]), config, json.loads(payload["history"]))


def read_saved_run(path: str | os.PathLike) -> SavedRun:
    """:func:`saved_run` of the checkpoint file at ``path``."""
    return saved_run(serialization.msgpack_restore(Path(path).read_bytes()), str(path))


def load_network(path: str | os.PathLike | None = None) -> tuple[dict, unet.UNetConfig, str]:
    """``(params, config, description)`` of a model file, a training checkpoint, or the bundled
    model (``path`` None), for programs that score either."""
    if path is None:
        return (*weights.load(), "bundled jaxdenoise/weights/model.msgpack")
    data = Path(path).read_bytes()
    payload = serialization.msgpack_restore(data)
    if isinstance(payload, dict) and "opt_state" in payload:
        run = saved_run(payload, str(path))
        return run.params, run.network, f"checkpoint {path} at step {run.step}"
    return (*weights.model_from_bytes(data, str(path)), f"model {path}")
