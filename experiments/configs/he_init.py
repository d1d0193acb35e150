"""Another arm of the ``assignment_paper`` A/B runs: the same run (same seed, so the same
examples and loss faces at every step) with every layer's weights initialised to its width
(``UNetConfig(weight_init="he")``) instead of N(0, 0.05).

Why: at N(0, 0.05) the first FeaSt layer already shrinks the signal about thirtyfold, to the size
of the biases, so at initialisation the coarse levels see almost nothing and get gradients 1e-6
to 1e-4 of the first layer's (``benchmarks/results/signal.json``): the U-Net is then in effect its two level-0
convolutions, a two-ring filter, and every arm so far has ended as a plain neighbourhood mean.
"""

import dataclasses

from experiments.configs import ExperimentConfig
from experiments.configs.assignment_paper import ab_config


def get_config() -> ExperimentConfig:
    config = ab_config("paper")
    network = dataclasses.replace(config.train.network, weight_init="he")
    return config.replace(train=config.train.replace(network=network))
