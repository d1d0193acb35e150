"""Stage 3b: the shipped network fine-tuned from stage 2 with half of each step's sampled faces
drawn near sharp features (``TrainConfig.sharp_fraction``), and the head seeing each face's own
normal (``UNetConfig.head_sees_normal``).

Why: given a clean test mesh, the stage-2 model's normals are 17-23 degrees off on faces within
one ring of a crease over 20 degrees and 2-3 degrees elsewhere (part_Lp, sharp_sphere, joint;
``benchmarks/bench_clean_input.py``): it blurs across sharp edges even when nothing is noisy.
Uniform sampling gives those faces 5-30% of the loss; the paired run ``head_normal`` (the head
alone, same example stream as stage 2) moved neither the training loss nor validation.
"""

import dataclasses

from jaxdenoise.train import TrainConfig

from experiments.configs import ExperimentConfig
from experiments.configs.head_normal import STAGE2
from experiments.configs.shipped import get_config as shipped_config


def get_config() -> ExperimentConfig:
    shipped = shipped_config()
    train: TrainConfig = shipped.train
    return shipped.replace(train=train.replace(
        steps=3_000,
        sharp_fraction=0.5,
        network=dataclasses.replace(train.network, head_sees_normal=True),
        init_from=STAGE2,
        validation_every=500,
    ))
