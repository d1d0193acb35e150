"""Stage 5 of the ``he_init`` lineage, to be resumed across sessions: 8,000 more steps from the
``he_long2`` model (``experiments/checkpoints/he_long2/model.msgpack``), the learning rate
restarted at 1.5e-4 and cosine-decayed to 1.5e-6, on new examples (``example_seed`` 3) and the
same validation meshes and draws (``seed``) as the earlier stages.

Why: each stage so far lowered the validation error at its end (``benchmarks/results/learning_curve.json``)
and the lineage still has fewer steps than the paper's 20,000. A smaller restart than he_long2's
2e-4, whose first 500 steps lost ground (9.03 against the 8.81 it started from), and a longer
decay, since most of he_long's gain came in its first 3,000 steps, while its rate was still high.
"""

from experiments.configs import ExperimentConfig
from experiments.configs.he_long import cosine_stage

STAGE4 = "experiments/checkpoints/he_long2/model.msgpack"


def get_config() -> ExperimentConfig:
    return cosine_stage(STAGE4, steps=8_000, learning_rate=1.5e-4, example_seed=3)
