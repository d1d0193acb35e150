"""The reference's training setting (reference.md, "Training") on the CNR training meshes:
20,000 steps of Adam at 1e-3 on 20k-face patches with 4,000 sampled faces, levels mixed.

Needs ``--data`` (default: ``../shared/meshes/synthetic``); about 6 hours on a 2-core CPU at the
measured ~1 s per step (benchmarks/results/train.json), minutes on a GPU.
"""

from jaxdenoise.training import TrainConfig

from experiments.configs import ExperimentConfig


def get_config() -> ExperimentConfig:
    return ExperimentConfig(
        train=TrainConfig(steps=20_000, patch_faces=20_000, sampled_faces=4_000, validation_every=1_000),
        data="../shared/meshes/synthetic",
        validation_meshes=3,
        baselines=None,
        tune_grid="full",
        tune_meshes=3,
    )
