"""The next stage of the bundled model (``he_blend3``, the blend of means and bilateral passes):
3,000 more steps from ``experiments/checkpoints/he_blend3/model.msgpack``, the learning rate
restarted at 7e-5 and cosine-decayed to 7e-7, on new examples (``example_seed`` 9) and the same
validation meshes and draws (``seed``) as the earlier stages.

Why: ``he_blend3`` ended at 8.05 on validation (7.97 at step 2,500), the lowest of any stage, and
``he_blend2`` after ``he_blend`` showed that a second, gentler stage of a blend still gains.
"""

from experiments.configs import ExperimentConfig
from experiments.configs.he_blend import blend_stage
from experiments.configs.he_blend3 import BILATERAL_PASSES

STAGE9 = "experiments/checkpoints/he_blend3/model.msgpack"


def get_config() -> ExperimentConfig:
    return blend_stage(STAGE9, steps=3_000, learning_rate=7e-5, example_seed=9, bilateral=BILATERAL_PASSES)
