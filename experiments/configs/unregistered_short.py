"""``unregistered_residual`` with a short coarse schedule for the multi-scale variant of ``python
-m experiments.unregistered``: (5, 5, 60) iterations from coarsest to finest instead of the
paper's (80, 20, 20).

Why: with the paper's schedule the multi-scale variant ended further from the clean surface than
the standard model (2.84 against 1.67 x 1e-3 of the diagonal, ``unregistered_residual``). On the
24 CNR training meshes, with the bundled model's pooled normals, every coarse iteration added
vertex distance, the fewer the less (``benchmarks/results/multiscale_pooled_train.json``: 0.670
x 1e-3 single-scale, 0.693 with (2, 2, 15), 0.719 with (5, 5, 15), 0.887 with (80, 20, 20)). The
finest level keeps the 60 iterations of the single-scale update it is compared with, so the
coarse levels add 10 iterations to it rather than replacing most of them. The single-scale
networks are unchanged by the option.
"""

from experiments.configs import ExperimentConfig
from experiments.configs.unregistered_residual import get_config as unregistered_residual_config


def get_config() -> ExperimentConfig:
    config = unregistered_residual_config()
    return config.replace(train=config.train.replace(multiscale_iterations=(5, 5, 60)))
