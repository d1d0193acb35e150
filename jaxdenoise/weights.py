"""Model files: one msgpack file holding the parameters and the network configuration.

A model file is a flax-msgpack dict ``{"format": 1, "config": {UNetConfig fields},
"params": {...}}`` (no pickle), so the configuration travels with the weights and a file can
never be applied to a network of another shape. :func:`save_model` is the one writer. The
weights bundled with the package live in ``jaxdenoise/weights/model.msgpack`` and are found with
:mod:`importlib.resources`.
"""

from __future__ import annotations

import hashlib
import os
from importlib import resources
from pathlib import Path

import numpy as np
from flax import serialization

from jaxdenoise.unet import UNetConfig

FORMAT = 1
BUNDLED = "model.msgpack"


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


def bundled_bytes() -> bytes | None:
    """The bytes of the model file shipped inside the package, or None where none is shipped."""
    resource = resources.files("jaxdenoise").joinpath("weights", BUNDLED)
    return resource.read_bytes() if resource.is_file() else None


def bundled_model() -> tuple[dict, UNetConfig] | None:
    """The weights shipped inside the package, or None where this version ships none."""
    data = bundled_bytes()
    return None if data is None else model_from_bytes(data, f"the bundled {BUNDLED}")


def load(path: str | os.PathLike | None = None) -> tuple[dict, UNetConfig]:
    """``(params, config)`` of the model file at ``path``, or of the bundled model (``path`` None)."""
    if path is not None:
        return load_model(path)
    bundled = bundled_model()
    if bundled is None:
        raise WeightsError(
            "no trained weights are bundled with this version of jaxdenoise: pass a model file "
            "(jaxdenoise.weights.load_model(path)), or for an untrained network "
            "jaxdenoise.unet.init_params(jax.random.key(0), jaxdenoise.unet.UNetConfig())"
        )
    return bundled


def resolve(params=None, config: UNetConfig | None = None) -> tuple[dict, UNetConfig]:
    """``(params, config)``: the caller's (``config`` defaulting to ``UNetConfig()``), else the
    bundled model's."""
    if params is not None:
        return params, (UNetConfig() if config is None else config)
    return load()


def sha256(path: str | os.PathLike | None = None) -> str:
    """The SHA-256 of the file at ``path``, or of the bundled model file (``path`` None)."""
    data = Path(path).read_bytes() if path is not None else bundled_bytes()
    if data is None:
        raise WeightsError("no model file is bundled with this version of jaxdenoise")
    return hashlib.sha256(data).hexdigest()


def _to_numpy(tree):
    if isinstance(tree, dict):
        return {k: _to_numpy(v) for k, v in tree.items()}
    return np.asarray(tree)
