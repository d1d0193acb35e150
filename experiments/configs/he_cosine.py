"""Stage 2 of the ``he_init`` network (the bundled model's run): 1,500 more steps from its
parameters (``experiments/checkpoints/he_init/model.msgpack``) with the learning rate
cosine-decayed from 5e-4 to 5e-6, everything else as ``he_init`` (the seed too, which also
decides the held-back validation meshes, so validations compare). Why: ``he_init`` ran at a
constant 1e-3 and was still improving when it stopped; the earlier lineage gained most from its
cosine stage."""

import dataclasses

from experiments.configs import ExperimentConfig
from experiments.configs.he_init import get_config as he_init_config

STAGE1 = "experiments/checkpoints/he_init/model.msgpack"


def get_config() -> ExperimentConfig:
    config = he_init_config()
    return config.replace(train=dataclasses.replace(
        config.train, steps=1_500, learning_rate=5e-4, schedule="cosine", init_from=STAGE1, validation_every=250))
