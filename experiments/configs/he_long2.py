"""Stage 4 of the ``he_init`` lineage, to be resumed across sessions: 6,000 more steps from the
``he_long`` model (``experiments/checkpoints/he_long/model.msgpack``, the bundled one), the
learning rate restarted at 2e-4 and cosine-decayed to 2e-6, on new examples (``example_seed``
2) and the same validation meshes and draws (``seed``) as the earlier stages.

Why: every stage so far lowered the validation error (9.57, 9.16, 8.81 degrees at their ends,
``benchmarks/results/learning_curve.json``), the last one mostly in its first 3,000 steps, and
the lineage has 8,000 of the paper's 20,000 steps. A session fits about 4,000 steps; the run
resumes exactly from its committed checkpoint (``experiments/checkpoints/he_long2/``).
"""

from experiments.configs import ExperimentConfig
from experiments.configs.he_long import cosine_stage

STAGE3 = "experiments/checkpoints/he_long/model.msgpack"


def get_config() -> ExperimentConfig:
    return cosine_stage(STAGE3, steps=6_000, learning_rate=2e-4, example_seed=2)
