"""A third arm of the ``assignment_paper`` / ``assignment_spread`` pair: the translation-invariant
FeaSt assignment of FeaStNet, ``u_m.(x_j - x_i) + c_m``, initialised as wide as
``assignment_spread`` (N(0, 1)). Same seed, so the same examples and loss faces at every step.

Why: under the random rotations of training the terms ``u.x_i`` and ``v.x_j`` of the paper's
form see absolute directions, which carry no information about a crease; only the part with
``v = -u`` compares a neighbour's normal with the face's own. The wide start of
``assignment_spread`` made the paper's assignment discriminative (largest weight 0.50) but
gained only 0.03-0.20 degrees. This form is a function of the difference alone, so a wide start
sorts the neighbours by how far their normals are from the face's own, as a bilateral filter does.
"""

from experiments.configs import ExperimentConfig
from experiments.configs.assignment_paper import ab_config
import dataclasses


def get_config() -> ExperimentConfig:
    config = ab_config("translation_invariant")
    network = dataclasses.replace(config.train.network, assignment_init_std=1.0)
    return config.replace(train=config.train.replace(network=network))
