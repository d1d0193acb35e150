"""An A/B pair from scratch, 1,000 steps each on the CNR training meshes (then resumed to 2,000
with ``--steps 2000``; ``experiments/checkpoints/assignment_ab/``): this one initialises
FeaSt's assignment weights as the reference does (N(0, 0.05)), ``assignment_spread`` with
N(0, 1). Everything else is stage 3's setting (the principal-axis frame, half
the loss faces near creases, the head seeing each face's normal) at a constant 1e-3, and the
seed is the same, so the two runs see the same examples and loss faces at every step and their
losses compare step by step (``python -m benchmarks.compare_runs``).

Why: the stage-3 model is still 16-21 degrees off at creases even on clean meshes, and its
assignment is close to uniform (``UNetConfig.assignment_init_std``).
"""

import dataclasses

from jaxdenoise.train import TrainConfig

from experiments.configs import ExperimentConfig
from experiments.configs.sharp import get_config as sharp_config

ASSIGNMENT = "paper"


def ab_config(assignment: str) -> ExperimentConfig:
    sharp = sharp_config()
    train: TrainConfig = sharp.train
    network = dataclasses.replace(train.network, assignment=assignment)
    return sharp.replace(train=train.replace(steps=1_000, schedule="constant", init_from=None, network=network,
                                             validation_every=250))


def get_config() -> ExperimentConfig:
    return ab_config(ASSIGNMENT)
