"""The blending network given bilateral filterings to blend as well: the ``he_blend2`` model
(``experiments/checkpoints/he_blend2/model.msgpack``) with ``UNetConfig.blend_bilateral = 5`` (its
head may also add the face's normal after 1-5 passes of bilateral normal filtering, at the
parameters tuned for the baseline), then 3,000 more steps from 1e-4 cosine-decayed to 1e-6, on new
examples (``example_seed`` 8) and the same validation meshes and draws (``seed``) as the earlier
stages.

Why: the blend of means lowered the smooth and detailed meshes' errors but rounded sharp edges
more (sharp_sphere n3 8.83 against the plain network's 8.42, ``quality_he_blend2.md``); a mean
blurs a crease, a bilateral filter keeps it. The new blend weights start at zero, so the run
starts from exactly ``he_blend2``'s normals.
"""

from experiments.configs import ExperimentConfig
from experiments.configs.he_blend import blend_stage

STAGE8 = "experiments/checkpoints/he_blend2/model.msgpack"
BILATERAL_PASSES = 5


def get_config() -> ExperimentConfig:
    return blend_stage(STAGE8, steps=3_000, learning_rate=1e-4, example_seed=8, bilateral=BILATERAL_PASSES)
