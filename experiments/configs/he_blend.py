"""The ``he_init`` lineage's sixth model (``he_long4``, the bundled one at 30,000 steps) given the
blend of filtered normals (``UNetConfig.filter_blend = 4``: its head may add a learned per-face
mix of the noisy normal and its 1-4-pass neighbourhood means), then 3,000 more steps from 1e-4
cosine-decayed to 1e-6, on new examples (``example_seed`` 6) and the same validation meshes and
draws (``seed``) as the earlier stages, so its validation compares with their 8.33 at the end.

Why: the bundled model is 6-22% worse than the best k-pass mean on face and bumpy_cube even after
600 more steps on those two alone (``benchmarks/results/fit_capacity.json``), and the lineage has
stopped gaining (``he_long5``: 8.30-8.47 for 6,000 steps). The blend weights start at zero, so
the run starts from exactly the bundled model's normals.
"""

from experiments.configs import ExperimentConfig
from experiments.configs.he_long import cosine_stage

STAGE6 = "experiments/checkpoints/he_long4/model.msgpack"
PASSES = 4


def blend_stage(init_from: str, steps: int, learning_rate: float, example_seed: int,
                bilateral: int = 0) -> ExperimentConfig:
    """``cosine_stage``'s setting with the head blending ``PASSES`` passes of filtered normals
    (and ``bilateral`` passes of bilateral filtering, ``UNetConfig.blend_bilateral``)."""
    config = cosine_stage(init_from, steps=steps, learning_rate=learning_rate, example_seed=example_seed)
    network = config.train.network.replace(filter_blend=PASSES, blend_bilateral=bilateral)
    return config.replace(train=config.train.replace(network=network))


def get_config() -> ExperimentConfig:
    return blend_stage(STAGE6, steps=3_000, learning_rate=1e-4, example_seed=6)
