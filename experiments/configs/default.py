"""The CPU-sized run of ``python -m experiments.synthetic``: under 15 minutes on 2 cores.

Sizes chosen by measurement (benchmarks/results/train.json, 2 loaded cores): a step on an
8k-face patch with 2,000 sampled faces takes about 0.3 s, the example's numpy preparation about
0.15 s, and every training example is an 8k-face patch of a 12k-30k-face procedural mesh, so
one padded shape (one compile) serves almost every step. 600 steps then take about 5 minutes,
leaving the rest for the baselines' tuning and the evaluation of 6 test meshes at 3 levels.
"""

from jaxdenoise.training import TrainConfig

from experiments.configs import ExperimentConfig


def get_config() -> ExperimentConfig:
    return ExperimentConfig(
        train=TrainConfig(
            steps=600,
            patch_faces=8_000,
            sampled_faces=2_000,
            validation_every=200,
            validation_patch_faces=8_000,
            log_every=25,
        ),
        procedural_train=9,
        procedural_test=6,
        procedural_train_faces=(12_000, 30_000),
        procedural_test_faces=(5_000, 10_000),
        validation_meshes=1,
        baselines=("bilateral", "laplacian", "taubin", "hc"),
        tune_grid="small",
        tune_meshes=2,
    )
