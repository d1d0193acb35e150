"""A stage of the bundled model (``he_blend3``) that learns every sign choice of its frame:
3,000 steps from ``experiments/checkpoints/he_blend3/model.msgpack`` with
``TrainConfig(frame_sign_flips=True)``, the learning rate restarted at 7e-5 and cosine-decayed to
7e-7, on new examples (``example_seed`` 10) and the same validation meshes and draws (``seed``)
as the earlier stages (validation runs in the frame's own signs, as ``denoise`` does by default).

Why: averaging the bundled network over the four sign choices of its principal axes
(``DenoiseOptions(frame_averaging="signs")``) lowers the error on the held-back training meshes
(7.24 to 7.08 degrees) but raises it on the meshes it was trained on (5.30 to 5.48), by up to 3.7
degrees on CAD parts that it has only ever seen in the signs their frame gives them
(``benchmarks/results/inference_options_he_blend3.json``, ``inference_options_train_he_blend3.json``).
Trained in all four, the average should be a plain ensemble gain.
"""

from experiments.configs import ExperimentConfig
from experiments.configs.he_blend import blend_stage
from experiments.configs.he_blend3 import BILATERAL_PASSES

STAGE9 = "experiments/checkpoints/he_blend3/model.msgpack"


def signs_stage(start: str, steps: int, learning_rate: float, example_seed: int) -> ExperimentConfig:
    """A blend stage (bilateral passes included) from the model file ``start``, each step in a
    random sign choice of the frame; the stages after this one use it too."""
    config = blend_stage(start, steps=steps, learning_rate=learning_rate, example_seed=example_seed,
                         bilateral=BILATERAL_PASSES)
    return config.replace(train=config.train.replace(frame_sign_flips=True))


def get_config() -> ExperimentConfig:
    return signs_stage(STAGE9, steps=3_000, learning_rate=7e-5, example_seed=10)
