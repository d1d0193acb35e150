"""Stage 7 of the ``he_init`` lineage, to be resumed across sessions: 8,000 more steps from the
``he_long4`` model (``experiments/checkpoints/he_long4/model.msgpack``), the learning rate
restarted at 7e-5 and cosine-decayed to 7e-7, on new examples (``example_seed`` 5) and the same
validation meshes and draws (``seed``) as the earlier stages.

Why: he_long4 (from 1e-4) lost ground for its first 1,000 steps (8.55 and 8.59 against the 8.43
it started from), then ended at 8.33 with its best windows from step 3,500 on
(``experiments/checkpoints/he_long4/history.json``); a smaller restart again, as the rate that
still helps shrinks with each stage.
"""

from experiments.configs import ExperimentConfig
from experiments.configs.he_long import cosine_stage

STAGE6 = "experiments/checkpoints/he_long4/model.msgpack"


def get_config() -> ExperimentConfig:
    return cosine_stage(STAGE6, steps=8_000, learning_rate=7e-5, example_seed=5)
