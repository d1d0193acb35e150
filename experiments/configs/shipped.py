"""The run behind the shipped model (``jaxdenoise/weights/model.msgpack``): the reference's
setting on the CNR training meshes (as ``paper``), with the network in the principal-axis frame
of each example (:mod:`jaxdenoise.frame`), started from the committed step-4190 checkpoint of
the ``paper`` run.

Why the frame: with absolute coordinates the ``paper`` run's training loss stopped falling after
about 400 steps (6.4 degrees from step 400 to 4190) and one fixed example under random rotations
stalls at 9.4 degrees, while without rotation it fits to 3.4 (benchmarks/results/rotation_fit.json).
In the frame the random rotations of training leave the network's inputs unchanged.
"""

import dataclasses

from jaxdenoise.train import TrainConfig

from experiments.configs import ExperimentConfig
from experiments.configs.paper import get_config as paper_config


def get_config() -> ExperimentConfig:
    paper = paper_config()
    train: TrainConfig = paper.train
    return paper.replace(train=train.replace(
        network=dataclasses.replace(train.network, frame="principal_axes"),
        init_from="experiments/checkpoints/cnr_paper/checkpoint.msgpack",
        validation_every=500,
    ))
