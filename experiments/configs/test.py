"""A tiny configuration for the test suite: every stage runs, in seconds (no claim on quality)."""

from jaxdenoise.training import TrainConfig
from jaxdenoise.unet import UNetConfig

from experiments.configs import ExperimentConfig


def get_config() -> ExperimentConfig:
    return ExperimentConfig(
        train=TrainConfig(
            steps=4,
            learning_rate=1e-2,
            patch_faces=800,
            sampled_faces=128,
            pool_size=2,
            validation_every=0,
            validation_patch_faces=800,
            log_every=2,
            # A small network compiles in a few seconds; the tests check the plumbing.
            network=UNetConfig(m=4, widths=(8, 16, 16), head_width=32),
            # The Chamfer losses of experiments.unregistered, cut down the same way.
            chamfer_points=2_048,
            chamfer_samples=256,
            vertex_iterations=10,
            multiscale_iterations=(4, 2, 2),
        ),
        procedural_train=3,
        procedural_test=1,
        procedural_train_faces=(1_000, 1_200),
        procedural_test_faces=(800, 900),
        validation_meshes=1,
        test_levels=("n2",),
        baselines=("laplacian",),
        tune_grid="small",
        tune_meshes=1,
        vertex_iterations=10,
    )
