"""The other side of the A/B pair of ``assignment_paper``: the same run with the FeaSt assignment
weights initialised 20 times wider (``UNetConfig.assignment_init_std=1.0`` instead of the
reference's 0.05), so that the softmax over the 9 weights starts discriminative.

Why: in the stage-3 model the first layer's assignment is nearly uniform after 11,000 steps
(the largest weight averages 0.17 per edge; uniform is 0.11), so each convolution is close to a
plain mean over the neighbourhood, which blurs creases.
"""

import dataclasses

from experiments.configs import ExperimentConfig
from experiments.configs.assignment_paper import ab_config


def get_config() -> ExperimentConfig:
    config = ab_config("paper")
    network = dataclasses.replace(config.train.network, assignment_init_std=1.0)
    return config.replace(train=config.train.replace(network=network))
