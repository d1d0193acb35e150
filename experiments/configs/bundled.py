"""The network bundled as ``jaxdenoise/weights/model.msgpack`` and the ten stages that trained it.

``get_config()`` is the last stage, whose full checkpoint is committed, so the run resumes or
goes on from it (``experiments/checkpoints/bundled/README.md``). Every stage shares
:func:`stage_config`'s setting on the CNR-layout training meshes and starts from the parameters
of the stage before; what each stage changed, and why, is in ``experiments/FINDINGS.md``.
"""

from experiments.configs import ExperimentConfig
from experiments.configs.paper import get_config as paper_config
from jaxdenoise.unet import UNetConfig

# The network of the last stage (model.msgpack's configuration).
NETWORK = UNetConfig(frame="principal_axes", head_sees_normal=True, weight_init="he", filter_blend=4,
                     blend_bilateral=5)

# name, steps, learning rate (cosine-decayed to 1/100 from stage 1 on), example seed, what the
# network had (blend passes, bilateral passes), sign flips. Each stage's init_from was the model
# file of the one before, in experiments/checkpoints/NAME/ at the commit FINDINGS names.
STAGES = (
    # name        steps   lr      seed  blend  bilateral  flips
    ("he_init",   2_000,  1e-3,   None, 0,     0,         False),
    ("he_cosine", 1_500,  5e-4,   None, 0,     0,         False),
    ("he_long",   4_500,  3e-4,   1,    0,     0,         False),
    ("he_long2",  6_000,  2e-4,   2,    0,     0,         False),
    ("he_long3",  8_000,  1.5e-4, 3,    0,     0,         False),
    ("he_long4",  8_000,  1e-4,   4,    0,     0,         False),
    ("he_blend",  3_000,  1e-4,   6,    4,     0,         False),
    ("he_blend2", 3_000,  7e-5,   7,    4,     0,         False),
    ("he_blend3", 3_000,  1e-4,   8,    4,     5,         False),
    ("he_signs",  3_000,  7e-5,   10,   4,     5,         True),
)
STAGE_NAMES = tuple(stage[0] for stage in STAGES)


def stage_config(name: str) -> ExperimentConfig:
    """The configuration stage ``name`` of :data:`STAGES` ran with."""
    if name not in STAGE_NAMES:
        raise ValueError(f"unknown stage {name!r}; the stages are {', '.join(STAGE_NAMES)}")
    index = STAGE_NAMES.index(name)
    _, steps, learning_rate, example_seed, blend, bilateral, flips = STAGES[index]
    paper = paper_config()
    previous = STAGE_NAMES[index - 1] if index else None
    train = paper.train.replace(
        steps=steps,
        learning_rate=learning_rate,
        schedule="cosine" if index else "constant",
        sharp_fraction=0.5,
        validation_every=250 if index < 2 else 500,
        example_seed=example_seed,
        network=NETWORK.replace(filter_blend=blend, blend_bilateral=bilateral),
        init_from=None if previous is None else f"experiments/checkpoints/{previous}/model.msgpack",
        frame_sign_flips=flips,
    )
    return paper.replace(train=train)


def get_config() -> ExperimentConfig:
    return stage_config(STAGE_NAMES[-1])
