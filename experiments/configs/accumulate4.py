"""Another arm of the ``assignment_paper`` A/B runs: the same examples in the same order (same
seed), but the gradients of 4 examples averaged into each Adam update
(``TrainConfig.accumulate=4``): 2,000 examples make 500 updates.

Why: every network tried settles within a few hundred steps at the loss of a plain
neighbourhood mean and stays there, whatever its assignment, frame, inputs or initialisation.
One mesh per update (the paper's setting) makes each update follow one shape's statistics;
averaging over several shapes asks whether that noise is what holds training at the mean.
Compare validations at equal examples seen.
"""

from experiments.configs import ExperimentConfig
from experiments.configs.assignment_paper import ab_config


def get_config() -> ExperimentConfig:
    config = ab_config("paper")
    return config.replace(train=config.train.replace(accumulate=4))
