"""The second stage of the local-frame network: the ``local_frame`` run (2,000 steps at a
constant 1e-3 from scratch, ``experiments/checkpoints/local/stage1.msgpack``) continued with the
learning rate cosine-decayed from 1e-3 to 1e-5, as stage 2 of the earlier shipped model was.
Everything else is ``local_frame``'s (per-face frames for the first convolution, the head seeing
each face's normal, half of the loss faces near creases), the seed included: it also decides
which training meshes are held back for validation, so the validations of the two stages compare.
"""

import dataclasses

from experiments.configs import ExperimentConfig
from experiments.configs.local_frame import get_config as local_frame_config

STAGE1 = "experiments/checkpoints/local/stage1.msgpack"


def get_config() -> ExperimentConfig:
    config = local_frame_config()
    return config.replace(train=dataclasses.replace(
        config.train, steps=2_500, schedule="cosine", init_from=STAGE1, validation_every=500))
