"""Another arm of the ``assignment_paper`` A/B runs: the same run (same seed, so the same
examples and loss faces at every step) with the first convolution in per-face frames
(``UNetConfig(frame="local")``, :mod:`jaxdenoise.local_frame`).

Why: the networks trained so far are, to within 2-3 degrees, a plain one- or two-pass mean of
the noisy normals (``benchmarks/results/mean_filter.json``), and neither a wider nor a
translation-invariant assignment moved their loss. A mean is right in every orientation; a
sharper filter must be learnt for each orientation a crease can take, unless every face sees its
neighbourhood in a frame of its own, which is what this arm does.
"""

import dataclasses

from experiments.configs import ExperimentConfig
from experiments.configs.assignment_paper import ab_config


def get_config() -> ExperimentConfig:
    config = ab_config("paper")
    network = dataclasses.replace(config.train.network, frame="local")
    return config.replace(train=config.train.replace(network=network))
