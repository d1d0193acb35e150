"""The CPU-sized run of ``python -m experiments.unregistered`` with the settings its comparison
settled on (experiments/FINDINGS.md): every layer initialised to its width, residual coarse heads
that start at the pooled fine normals, and a short coarse schedule (2, 2, 60) for the multi-scale
variant. Other schedules: ``--set train.multiscale_iterations=80,20,20``."""

from experiments.configs import ExperimentConfig
from experiments.configs.default import get_config as default_config


def get_config() -> ExperimentConfig:
    config = default_config()
    network = config.train.network.replace(weight_init="he", coarse_heads="residual")
    return config.replace_train(network=network, multiscale_iterations=(2, 2, 60))
