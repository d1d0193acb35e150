"""The stage after ``he_signs``: 3,000 more steps in every sign choice of the frame, from
``experiments/checkpoints/he_signs/model.msgpack``, the learning rate restarted at 5e-5 and
cosine-decayed to 5e-7, on new examples (``example_seed`` 11) and the same validation meshes and
draws (``seed``) as the earlier stages.

Why: ``he_signs`` was the first stage trained with ``frame_sign_flips`` and its validation error
was still the lowest of any stage at its last step (7.75 degrees, against 7.85 or more before);
one more stage at a lower rate tests whether that gain keeps growing.
"""

from experiments.configs import ExperimentConfig
from experiments.configs.he_signs import signs_stage

STAGE10 = "experiments/checkpoints/he_signs/model.msgpack"


def get_config() -> ExperimentConfig:
    return signs_stage(STAGE10, steps=3_000, learning_rate=5e-5, example_seed=11)
