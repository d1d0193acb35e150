"""The CPU-sized run (``default``) with every layer's initial weights scaled to its width
(``UNetConfig(weight_init="he")``), for ``python -m experiments.unregistered --config
unregistered_he``.

Why: at the reference's N(0, 0.05) the coarse levels of the U-Net see almost nothing at the start
and get gradients 1e-6 to 1e-4 of the first layer's (``benchmarks/results/signal.json``). The
multi-scale variant's level-1 and level-2 heads read exactly those coarse features, so with the
reference initialisation they start from, and learn from, almost no signal; on the CNR meshes the
same change lowered validation error at every step (``benchmarks/results/he_init_vs_paper.json``).
"""

import dataclasses

from experiments.configs import ExperimentConfig
from experiments.configs.default import get_config as default_config


def get_config() -> ExperimentConfig:
    config = default_config()
    network = dataclasses.replace(config.train.network, weight_init="he")
    return config.replace(train=config.train.replace(network=network))
