"""The scan model (issue: depth-camera scans, paper 7.3): the bundled network with the border
channel, fine-tuned on a mix of the CNR training meshes and simulated depth-camera scans of them.

    python -m experiments.synthetic --config scans --workdir experiments/checkpoints/scans --train-only

The network is the bundled one plus a seventh input, 1 on faces with an edge on the mesh's
boundary (scans have holes and several parts); the run starts from the bundled model, the new
input's weights at zero, so its first step is the bundled model's. Each fitted mesh gives
``scan_views`` scans (:mod:`jaxdenoise.scans`: 320 x 240 depth maps, Kinect v1 noise along the
rays, one draw each); the three held-back meshes' scans join the validation. Scored by
``python -m benchmarks.bench_scans_gt``.
"""

from experiments.configs import ExperimentConfig
from jaxdenoise.training import TrainConfig
from experiments.configs.bundled import get_config as bundled_config

BUNDLED_MODEL = "jaxdenoise/weights/model.msgpack"


def short_stage(train: TrainConfig, **changes) -> TrainConfig:
    """``train`` as a short stage from the bundled model: 600 steps at 5e-5 (cosine) on 8k-face
    patches (the last bundled stage used 20k), then ``changes``. Config ``cascade`` shares it."""
    return train.replace(steps=600, learning_rate=5e-5, schedule="cosine", patch_faces=8_000, sampled_faces=2_000,
                         validation_every=200, refresh_every=2, example_seed=11, init_from=BUNDLED_MODEL,
                         **changes)


def get_config() -> ExperimentConfig:
    bundled = bundled_config()
    network = bundled.train.network.replace(border_channel=True, in_features=7)
    return bundled.replace(train=short_stage(bundled.train, network=network), scan_views=3)
