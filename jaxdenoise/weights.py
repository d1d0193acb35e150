"""Model files: one msgpack file holding the parameters and the network configuration.

A model file is a flax-msgpack dict ``{"format": 1, "config": {UNetConfig fields},
"params": {...}}`` (no pickle), so the configuration travels with the weights and a file can
never be applied to a network of another shape. :func:`save_model` is the one writer. The
models bundled with the package (:data:`BUNDLED_MODELS`: ``default``, and ``scan``, fine-tuned on
simulated depth-camera scans) live in ``jaxdenoise/weights/`` and are found with :mod:`importlib.resources`.
"""

from __future__ import annotations

import hashlib
import os
from importlib import resources
from pathlib import Path

import numpy as np
from flax import serialization

from jaxdenoise.options import MODELS
from jaxdenoise.unet import UNetConfig

FORMAT = 1
BUNDLED = "model.msgpack"
# name (options.MODELS) -> file in jaxdenoise/weights/: the default model, and the one fine-tuned
# on depth-camera scans with the border channel (experiments/configs/scans.py, scans_gt.json).
BUNDLED_MODELS = dict(zip(MODELS, (BUNDLED, "scan.msgpack")))


NO_WEIGHTS = ("no trained weights are bundled with this version of jaxdenoise: pass a model file "
              "(jaxdenoise.weights.load_model(path)), or for an untrained network "
              "jaxdenoise.unet.init_params(jax.random.key(0), jaxdenoise.unet.UNetConfig())")


class WeightsError(ValueError):
    """A weights file that is missing, unreadable, or not a jaxdenoise model."""


def model_to_bytes(params, config: UNetConfig) -> bytes:
    return serialization.msgpack_serialize({"format": FORMAT, "config": config.to_dict(), "params": _to_numpy(params)})


def model_from_bytes(data: bytes, source: str = "weights") -> tuple[dict, UNetConfig]:
    try:
        payload = serialization.msgpack_restore(data)
    except Exception as error:  # msgpack raises several unrelated types on garbage
        raise WeightsError(f"{source} is not a jaxdenoise model file ({type(error).__name__}: {error})") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT or "params" not in payload:
        raise WeightsError(f"{source} is not a jaxdenoise model file (format {FORMAT} expected)")
    try:
        config = UNetConfig.from_dict(payload["config"], source)
    except (TypeError, ValueError) as error:
        raise WeightsError(f"{source} has a network configuration this version cannot run: {error}") from None
    return payload["params"], config


def save_model(path: str | os.PathLike, params, config: UNetConfig) -> Path:
    """Writes a model file atomically (a run killed mid-write leaves the old file intact)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(model_to_bytes(params, config))
    os.replace(tmp, path)
    return path


def load_model(path: str | os.PathLike) -> tuple[dict, UNetConfig]:
    path = Path(path)
    if not path.is_file():
        raise WeightsError(f"no weights file at {path}")
    return model_from_bytes(path.read_bytes(), str(path))


def _bundled_file(model: str) -> str:
    if model not in BUNDLED_MODELS:
        raise WeightsError(f"unknown bundled model {model!r}; the bundled models are {', '.join(BUNDLED_MODELS)}")
    return BUNDLED_MODELS[model]


def _resource_bytes(name: str) -> bytes | None:
    """The bytes of ``jaxdenoise/weights/NAME``, or None where this version does not ship it."""
    resource = resources.files("jaxdenoise").joinpath("weights", name)
    return resource.read_bytes() if resource.is_file() else None


def bundled_bytes(model: str = "default") -> bytes | None:
    """The bytes of the bundled model ``model`` (:data:`BUNDLED_MODELS`), or None where this
    version does not ship it."""
    return _resource_bytes(_bundled_file(model))


def _shipped_bytes(name: str) -> bytes:
    """The bytes of ``jaxdenoise/weights/NAME`` (a route's network, :mod:`jaxdenoise.routing`);
    WeightsError where it is missing (:data:`NO_WEIGHTS` where no weights are shipped at all)."""
    data = _resource_bytes(name)
    if data is None:
        raise WeightsError(NO_WEIGHTS if name == BUNDLED or _resource_bytes(BUNDLED) is None
                           else f"the bundled network {name} is not shipped with this version")
    return data


def bundled_file_model(name: str) -> tuple[dict, UNetConfig]:
    """``(params, config)`` of the file ``name`` in ``jaxdenoise/weights/``."""
    return model_from_bytes(_shipped_bytes(name), f"the bundled {name}")


def sha256_of_bundled_file(name: str) -> str:
    """The SHA-256 of ``jaxdenoise/weights/NAME``."""
    return hashlib.sha256(_shipped_bytes(name)).hexdigest()


def bundled_model(model: str = "default") -> tuple[dict, UNetConfig] | None:
    """The bundled model ``model``'s ``(params, config)``, or None where this version ships none."""
    data = bundled_bytes(model)
    return None if data is None else model_from_bytes(data, f"the bundled {_bundled_file(model)}")


def load(path: str | os.PathLike | None = None, model: str = "default") -> tuple[dict, UNetConfig]:
    """``(params, config)`` of the model file at ``path``, or of the bundled model ``model``
    (``path`` None)."""
    if path is not None:
        return load_model(path)
    bundled = bundled_model(model)
    if bundled is None and model != "default":
        raise WeightsError(f"the bundled model {model!r} ({_bundled_file(model)}) is not shipped with this version")
    if bundled is None:
        raise WeightsError(NO_WEIGHTS)
    return bundled


def resolve(params=None, config: UNetConfig | None = None) -> tuple[dict, UNetConfig]:
    """``(params, config)``: the caller's (``config`` defaulting to ``UNetConfig()``), else the
    bundled model's."""
    if params is not None:
        return params, (UNetConfig() if config is None else config)
    return load()


def sha256(path: str | os.PathLike | None = None, model: str = "default") -> str:
    """The SHA-256 of the file at ``path``, or of the bundled model ``model``'s (``path`` None)."""
    data = Path(path).read_bytes() if path is not None else bundled_bytes(model)
    if data is None:
        raise WeightsError("no model file is bundled with this version of jaxdenoise")
    return hashlib.sha256(data).hexdigest()


def _to_numpy(tree):
    if isinstance(tree, dict):
        return {k: _to_numpy(v) for k, v in tree.items()}
    return np.asarray(tree)
