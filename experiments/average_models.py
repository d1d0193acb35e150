"""Averages the parameters of several model files of one network: a "model soup" of stages.

    python -m experiments.average_models OUT.msgpack A.msgpack B.msgpack [C.msgpack ...]

Consecutive fine-tuning stages of one model (for example ``he_signs``, ``he_signs2`` and
``he_signs3``, each started from the one before) stay in one basin of the loss. The mean of their
weights is then a model of its own, often better than each (stochastic weight averaging, Izmailov
et al. 2018; model soups, Wortsman et al. 2022). Every file must hold the same network
configuration and parameter shapes; the result is written as a model file that ``--model``
options and ``experiments.ship`` read like any other.
"""

from __future__ import annotations

import argparse
import sys

import jax
import numpy as np

from jaxdenoise import weights


def average(models: list[tuple[dict, object]]) -> tuple[dict, object]:
    """``(mean parameters, network configuration)`` of ``[(params, config), ...]``; refuses models
    whose configurations or parameter shapes differ."""
    if len(models) < 2:
        raise ValueError(f"averaging needs at least two models, got {len(models)}")
    first_params, config = models[0]
    structure = jax.tree_util.tree_structure(first_params)
    shapes = [np.shape(leaf) for leaf in jax.tree_util.tree_leaves(first_params)]
    for index, (params, other) in enumerate(models[1:], start=2):
        if other != config:
            raise ValueError(f"model {index} has network {other}, model 1 has {config}")
        if jax.tree_util.tree_structure(params) != structure or \
                [np.shape(leaf) for leaf in jax.tree_util.tree_leaves(params)] != shapes:
            raise ValueError(f"model {index} has other parameter names or shapes than model 1")
    mean = jax.tree_util.tree_map(lambda *leaves: np.mean(np.stack([np.asarray(x, np.float64) for x in leaves]), 0)
                                  .astype(np.asarray(leaves[0]).dtype), *(params for params, _ in models))
    return mean, config


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("out", help="the model file to write")
    parser.add_argument("models", nargs="+", help="model files of one network (two or more)")
    args = parser.parse_args(argv)
    try:  # average() refuses fewer than two models, and models of other networks
        params, config = average([weights.load_model(path) for path in args.models])
    except ValueError as error:  # weights.WeightsError included
        parser.error(str(error))
    print(f"wrote {weights.save_model(args.out, params, config)}: the mean of {', '.join(args.models)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
