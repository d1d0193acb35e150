"""Another arm of the ``assignment_paper`` A/B runs: ``he_init`` (every layer initialised to its
width) with the first convolution in per-face frames (``local_frame``'s
``UNetConfig(frame="local")``), the same seed, so the same examples and loss faces at every step.

Why: the two changes helped in different ways. Per-face frames reached 9.82 degrees of
validation at step 250 (``he_init``: 10.94) but then stayed near 9.8 to step 1,000 at the
reference's initialisation, whose coarse levels get almost no gradient
(``benchmarks/results/signal.json``); ``he_init`` kept gaining, to 9.57 at step 2,000
(``experiments/checkpoints/assignment_ab/*_history.json``). The bundled model, of the ``he_init``
lineage, still blurs across creases even on clean input (``benchmarks/results/clean_input.json``),
which is what per-face frames are for.
"""

import dataclasses

from experiments.configs import ExperimentConfig
from experiments.configs.he_init import get_config as he_init_config


def get_config() -> ExperimentConfig:
    config = he_init_config()
    network = dataclasses.replace(config.train.network, frame="local")
    return config.replace(train=config.train.replace(network=network))
