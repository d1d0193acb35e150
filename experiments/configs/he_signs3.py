"""The stage after ``he_signs2``: 6,000 steps in every sign choice of the frame, from
``experiments/checkpoints/he_signs2/model.msgpack``, the learning rate restarted at 1e-4 and
cosine-decayed to 1e-6, on new examples (``example_seed`` 12) and the same validation meshes and
draws (``seed``) as the earlier stages.

Why: ``he_signs2`` (3,000 steps from 5e-5) ended validation at 7.70 against ``he_signs``' 7.75
and gained only 0.01-0.03 degrees per level on the test set; short restarts at ever lower rates
have stopped paying. A longer stage at the rate of ``he_blend3`` (1e-4) gives the sign-flip
augmentation room to move the network further. It runs longer than a session: resume it from
its committed checkpoint.
"""

from experiments.configs import ExperimentConfig
from experiments.configs.he_signs import signs_stage

STAGE11 = "experiments/checkpoints/he_signs2/model.msgpack"


def get_config() -> ExperimentConfig:
    return signs_stage(STAGE11, steps=6_000, learning_rate=1e-4, example_seed=12)
