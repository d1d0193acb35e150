"""``unregistered_residual`` on low-frequency noise (``TrainConfig(noise_kind="smooth")``), for
training and test alike: ``python -m experiments.unregistered --config unregistered_smooth``.

Why: the multi-scale vertex update is meant for errors wider than a vertex's one ring (paper 6.5:
the artifacts of Poisson reconstructions), while CNR's model moves each vertex independently.
Given the clean normals, on CNR test meshes with that white noise the multi-scale update ends
further from the surface than the single-scale one on all 12 cases (0.191 against 0.077 x 1e-3 of
the diagonal, ``benchmarks/results/multiscale_pooled_clean.json``), but with smooth noise of the
same levels it ends closer on 11 of 12 (0.454 against 0.659; 9 of 12 against 120 single-scale
iterations, 0.547; ``benchmarks/results/multiscale_pooled_clean_smooth.json``). This run asks whether a trained
multi-scale network pays off there too. Everything else (shapes, steps, the residual coarse heads,
the Chamfer variants starting from the standard model) is as in ``unregistered_residual``.
"""

from experiments.configs import ExperimentConfig
from experiments.configs.unregistered_residual import get_config as unregistered_residual_config


def get_config() -> ExperimentConfig:
    config = unregistered_residual_config()
    return config.replace(train=config.train.replace(noise_kind="smooth"))
