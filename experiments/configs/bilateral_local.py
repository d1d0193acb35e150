"""The network given each face's bilateral-filtered normal as three more inputs
(``UNetConfig(prefilter="bilateral")``), in per-face frames (``frame="local"``), from scratch on
the CNR training meshes: 3,000 steps, the learning rate cosine-decayed from 1e-3 to 1e-5, and
otherwise the setting of the ``assignment_paper`` arm (same seed, so the same examples and loss
faces at every step: half near creases, the head seeing each face's normal).

Why: every network trained here without it, whatever its assignment or frame, converges in a few
hundred steps to a one- or two-pass mean of the noisy normals (``bench_mean_filter``), which
tuned bilateral normal filtering beats on every CAD mesh. CNR (Wang et al. 2016) regresses from
filtered normals for the same reason; here the network can start from the filter's answer and
learn what it gets wrong.
"""

import dataclasses

from experiments.configs import ExperimentConfig
from experiments.configs.assignment_paper import ab_config


def get_config() -> ExperimentConfig:
    config = ab_config("paper")
    network = dataclasses.replace(config.train.network, frame="local", prefilter="bilateral", in_features=9)
    return config.replace(train=config.train.replace(network=network, steps=3_000, schedule="cosine",
                                                     validation_every=250))
