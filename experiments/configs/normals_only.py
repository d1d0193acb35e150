"""Another arm of the ``assignment_paper`` A/B runs: the same run (same seed, so the same
examples and loss faces at every step) with the network blind to barycentres
(``UNetConfig.barycentre_features=False``): its convolutions see the face normals only.

Why: every arm so far (the paper's assignment, the wide start, the translation-invariant form)
trains to the same loss, step for step, and the trained model's normals are within 2-3 degrees
of a plain one- or two-pass neighbourhood mean of the noisy normals
(``benchmarks/results/mean_filter.json``). In the principal-axis frame, positions say where a
face sits on a training shape, a cue that does not carry over to new shapes; this arm asks
whether it holds the network back.
"""

import dataclasses

from experiments.configs import ExperimentConfig
from experiments.configs.assignment_paper import ab_config


def get_config() -> ExperimentConfig:
    config = ab_config("paper")
    network = dataclasses.replace(config.train.network, barycentre_features=False)
    return config.replace(train=config.train.replace(network=network))
