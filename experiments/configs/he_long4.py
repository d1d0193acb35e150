"""Stage 6 of the ``he_init`` lineage, to be resumed across sessions: 8,000 more steps from the
``he_long3`` model (``experiments/checkpoints/he_long3/model.msgpack``), the learning rate
restarted at 1e-4 and cosine-decayed to 1e-6, on new examples (``example_seed`` 4) and the same
validation meshes and draws (``seed``) as the earlier stages.

Why: he_long3 (from 1.5e-4) lost no ground at its restart (8.55 at step 500 against the 8.58 it
started from) and ended at 8.43, its gains flattening after step 6,000
(``experiments/checkpoints/he_long3/history.json``); a smaller restart again, as the rate that
still helps shrinks with each stage.
"""

from experiments.configs import ExperimentConfig
from experiments.configs.he_long import cosine_stage

STAGE5 = "experiments/checkpoints/he_long3/model.msgpack"


def get_config() -> ExperimentConfig:
    return cosine_stage(STAGE5, steps=8_000, learning_rate=1e-4, example_seed=4)
