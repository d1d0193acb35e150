"""Stage 3 of the ``he_init`` lineage (session 5): 4,500 more steps from the bundled model's
parameters (``experiments/checkpoints/he_cosine/model.msgpack``), the learning rate restarted at
3e-4 and cosine-decayed to 3e-6, new examples (``example_seed``) and the same validation meshes
and draws (``seed``) as the two earlier stages, so their validations compare.

Why: the paper trains 20,000 steps; the lineage had 3,500. ``he_init`` flattened out at a
constant 1e-3 (training loss about 8.7 degrees from step 750 to 2,000) while ``he_cosine``'s
decay took it to about 8.0, so the gain is in the lower learning rates, and a warm restart
below ``he_cosine``'s peak keeps most of what it reached.
"""

import dataclasses

from experiments.configs import ExperimentConfig
from experiments.configs.he_init import get_config as he_init_config

STAGE2 = "experiments/checkpoints/he_cosine/model.msgpack"


def cosine_stage(init_from: str, steps: int, learning_rate: float, example_seed: int) -> ExperimentConfig:
    """``he_init``'s setting from ``init_from``'s parameters, the learning rate cosine-decayed from
    ``learning_rate`` to a hundredth of it, on the examples of ``example_seed``."""
    config = he_init_config()
    return config.replace(train=dataclasses.replace(
        config.train, steps=steps, learning_rate=learning_rate, schedule="cosine", init_from=init_from,
        validation_every=500, example_seed=example_seed))


def get_config() -> ExperimentConfig:
    return cosine_stage(STAGE2, steps=4_500, learning_rate=3e-4, example_seed=1)
