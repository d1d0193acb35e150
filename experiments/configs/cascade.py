"""A second stage for the bundled model (issue 26's cascade, beyond the paper): the bundled
network, started from its own weights, fine-tuned on what the bundled model and the vertex update
make of each example (``TrainConfig.cascade_from``, :mod:`jaxdenoise.training.cascade`).

    python -m experiments.synthetic --config cascade --workdir experiments/checkpoints/cascade --train-only

The recipe is the short stage of config ``scans`` without the scans or the border channel (600
steps at 5e-5 on 8k-face patches, which by itself lowered five of the six bars), so the control
is that stage: what the cascade adds is the first stage in front. Starting from the bundled
weights, step 0 is the bundled network applied twice.
"""

from experiments.configs import ExperimentConfig
from experiments.configs.bundled import get_config as bundled_config
from experiments.configs.scans import BUNDLED_MODEL, short_stage


def get_config() -> ExperimentConfig:
    bundled = bundled_config()
    return bundled.replace(train=short_stage(bundled.train, cascade_from=BUNDLED_MODEL))
