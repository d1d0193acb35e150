"""Stage 2 of the shipped model's training (``experiments/checkpoints/shipped/stages.json``; its
parameters are ``experiments/checkpoints/shipped/stage2.msgpack``, which the ``sharp`` config,
the stage behind the bundled weights, starts from): the reference's
setting on the CNR training meshes (as ``paper``: Adam from 1e-3, 20k-face patches, 4,000 sampled
faces, a fresh random rotation per step, levels mixed), with two changes made by measurement on
this 2-core CPU:

- the network works in the principal-axis frame of each example (:mod:`jaxdenoise.frame`). With
  absolute coordinates the ``paper`` run's training loss stopped falling after about 400 steps
  (6.4 degrees from step 400 to 4190), and one fixed example under random rotations stalls at
  9.4 degrees while without rotation it fits to 3.4 (``benchmarks/bench_rotation_fit.py``). In
  the frame, the random rotations no longer have to be learnt.
- a cosine decay of the learning rate over the run's steps, to settle in the few thousand
  steps this CPU allows.

It starts from the parameters of ``experiments/checkpoints/shipped/stage1.msgpack``: 850 steps at a constant 1e-3
in the frame, themselves started from the committed step-4190 checkpoint of the ``paper`` run.
"""

import dataclasses

from jaxdenoise.train import TrainConfig

from experiments.configs import ExperimentConfig
from experiments.configs.paper import get_config as paper_config

STAGE1 = "experiments/checkpoints/shipped/stage1.msgpack"


def get_config() -> ExperimentConfig:
    paper = paper_config()
    train: TrainConfig = paper.train
    return paper.replace(train=train.replace(
        steps=3_000,
        schedule="cosine",
        network=dataclasses.replace(train.network, frame="principal_axes"),
        init_from=STAGE1,
        validation_every=500,
    ))
