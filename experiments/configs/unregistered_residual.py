"""``unregistered_he`` with residual coarse heads (``UNetConfig(coarse_heads="residual")``) for the
multi-scale variant of ``python -m experiments.unregistered``: its level-1 and level-2 normals
start as the normalised means of the finer level's normals and the heads learn a correction.

Why: with direct heads the multi-scale variant ended further from the clean surface than the
noisy input (3.60 against 3.19 x 1e-3 of the diagonal, ``unregistered_he``), its fresh coarse
heads steering 100 of the update's 120 iterations from random normals. Pooled normals are a
known start: with the bundled model's normals on CNR test meshes they cost the update 7-60 %
in vertex distance (``benchmarks/results/multiscale_pooled.json``); on this run's meshes, with
its standard model's normals, they turned out to cost 56 % on average
(``benchmarks/results/multiscale_start.json``). The single-scale networks are
unchanged by the option (it acts on the multi-scale heads only).
"""

import dataclasses

from experiments.configs import ExperimentConfig
from experiments.configs.unregistered_he import get_config as unregistered_he_config


def get_config() -> ExperimentConfig:
    config = unregistered_he_config()
    network = dataclasses.replace(config.train.network, coarse_heads="residual")
    return config.replace(train=config.train.replace(network=network))
