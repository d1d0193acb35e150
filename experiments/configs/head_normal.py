"""Stage 3: the shipped network with ``UNetConfig.head_sees_normal``, fine-tuned from stage 2.

Why: the stage-2 model, given a *clean* test mesh, returns normals 5-8 degrees off (part_Lp 8.3,
sharp_sphere 7.5, nicolo 5.2), about what it returns for a noisy one, and a second pass over its
own output makes things worse. It blurs: every FeaSt convolution averages over a face's whole
neighbourhood, so no face sees its own normal apart from those of the faces around it. Here the
level-0 head also gets the face's input normal. The new weights start at zero, so step 0
computes exactly what stage 2 computes, and the same example stream (seed 0) as stage 2's allows
a paired comparison with ``experiments/checkpoints/shipped/stage2_history.json``.
"""

import dataclasses

from jaxdenoise.train import TrainConfig

from experiments.configs import ExperimentConfig
from experiments.configs.shipped import get_config as shipped_config

STAGE2 = "experiments/checkpoints/shipped/stage2.msgpack"


def get_config() -> ExperimentConfig:
    shipped = shipped_config()
    train: TrainConfig = shipped.train
    return shipped.replace(train=train.replace(
        steps=2_000,
        network=dataclasses.replace(train.network, head_sees_normal=True),
        init_from=STAGE2,
        validation_every=250,
    ))
