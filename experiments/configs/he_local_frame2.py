"""A third arm of the ``he_init`` A/B runs: ``he_local_frame`` with each face's frame taken from
a two-ring mean of the noisy normals (``UNetConfig(frame_rings=2)``), the same seed, so the same
examples and loss faces at every step.

Why: with one-ring frames, at equal steps, the test error fell at n1 (5.76 against 6.04 degrees)
and rose at n2 and n3 (7.19 against 6.92, 8.76 against 7.96;
``benchmarks/results/quality_he_local_frame.json`` against ``quality_he_init.json``). The guess
this run tests: at high noise a one-ring mean of about 13 noisy normals tilts from face to face,
so neighbouring faces' features, which the deeper layers mix, come from frames that disagree.
The two-ring mean averages several times as many normals.
"""

import dataclasses

from experiments.configs import ExperimentConfig
from experiments.configs.he_local_frame import get_config as he_local_frame_config


def get_config() -> ExperimentConfig:
    config = he_local_frame_config()
    network = dataclasses.replace(config.train.network, frame_rings=2)
    return config.replace(train=config.train.replace(network=network))
