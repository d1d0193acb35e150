"""Training the U-Net on (noisy, clean) mesh pairs (paper 6.2, 6.4-6.5), driven by optax.

    config.py      TrainConfig: everything that decides a run
    examples.py    training meshes, examples (patches, noise, padding) and the example pool
    cascade.py     a cascade's first stage, which denoises examples before a second network sees them
    coarse.py      coarse (decimated) versions of training meshes, for coarse examples
    losses.py      the angle and Chamfer losses, the optimiser and the jitted steps
    checkpoint.py  the whole state of a run, saved and resumed exactly
    graft.py       a fine-tuning run's start from a saved network it extends, and which weights are new
    loop.py        train(): the loop, validation and checkpoints
    batch.py       batches of patches as one disjoint padded graph per device
    distributed.py data parallelism over devices, several processes (jax.distributed)

This package may use the product modules; the product never imports it.
"""

from jaxdenoise.training.checkpoint import TrainState, load_network, read_saved_run, saved_run
from jaxdenoise.training.config import LOSSES, TrainConfig, config_from_dict, config_to_dict
from jaxdenoise.training.examples import (Example, TrainingMesh, load_cnr_meshes, make_example, manifest_categories,
                                          scan_training_meshes, split_validation, training_mesh)
from jaxdenoise.training import distributed
from jaxdenoise.training.loop import TrainResult, train

__all__ = [
    "LOSSES", "Example", "TrainConfig", "TrainResult", "TrainState", "TrainingMesh", "config_from_dict",
    "config_to_dict", "load_cnr_meshes", "load_network", "make_example", "manifest_categories", "read_saved_run",
    "saved_run", "scan_training_meshes", "split_validation", "train", "training_mesh",
]
