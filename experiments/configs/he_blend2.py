"""The next stage of the blending network: 3,000 more steps from
the ``he_blend`` model (``experiments/checkpoints/he_blend/model.msgpack``), the learning rate
restarted at 7e-5 and cosine-decayed to 7e-7, on new examples (``example_seed`` 7) and the same
validation meshes and draws (``seed``) as the earlier stages.

Why: ``he_blend`` gained where the plain network had stopped (validation 8.27 after 3,000 steps
against 8.33; ``he_long5``'s 6,000 plain steps stayed at 8.30-8.47), so the blend is where more
steps may still pay.
"""

from experiments.configs import ExperimentConfig
from experiments.configs.he_blend import blend_stage

STAGE7 = "experiments/checkpoints/he_blend/model.msgpack"


def get_config() -> ExperimentConfig:
    return blend_stage(STAGE7, steps=3_000, learning_rate=7e-5, example_seed=7)
