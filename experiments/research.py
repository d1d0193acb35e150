"""Issue 26's research arms: short runs from scratch, each changing one thing of a reference arm.

    python -m experiments.research reference bilateral_edges     # those arms, one after another
    python -m experiments.research --all                         # every arm of ARMS
    python -m experiments.research --list                        # the arms and what each changes

Every arm starts from the same base (:func:`base_config`: the bundled network family trained
from scratch, as stage ``he_init`` was, on patches small enough for a short step) and changes
only what its :class:`Arm` says. Arms that change the network alone see the same examples, the
same rotations and the same loss faces in the same order as the reference arm: the examples are
drawn from the training fields of the configuration, never from the network's. Each arm is
validated on the held-back training meshes every ``VALIDATE_EVERY`` steps and, at each of those
steps too, scored on the clean originals of the CAD training meshes
(:func:`experiments.evaluation.crease_errors`), and arms are compared by that crease error's
mean over the second half of the run.

Per arm, ``experiments/checkpoints/research/ARM/`` holds ``checkpoint.msgpack`` (the whole run
state, resumed by a rerun; committed only for a run longer than a session, which the next
session resumes), ``model.msgpack``, ``history.json`` and ``run.json``
(wall time per session, the crease error by step); the arm's rows replace its earlier ones in
``benchmarks/results/research.json``.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import math
import os
import platform
import shutil
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from experiments import evaluation
from experiments.configs import ExperimentConfig, bundled, get_config, override_all, validate
import numpy as np

from jaxdenoise import patches, pipeline, refinement, training, weights
from jaxdenoise.training import cascade, examples

REPO = Path(__file__).resolve().parent.parent
STEPS = 1_500
VALIDATE_EVERY = 250
# Chosen by measurement on this 2-core machine (see the commit that set them): a step, including
# the example it builds, takes about 0.3 s when the machine is quiet.
PATCH_FACES = 5_000
SAMPLED_FACES = 2_000
RESULTS_NAME = "research"
# The cascade's first stage (arm 4): the reference arm's model, committed; relative to the
# checkout, where the command runs.
REFERENCE_MODEL = "experiments/checkpoints/research/reference/model.msgpack"


@dataclass(frozen=True)
class Arm:
    """One candidate: a name, what it changes in a line, and its overrides of the base config.

    Attributes:
      name: the arm's folder and its ``arm`` key in the results.
      changed: what differs from the reference arm, in one line.
      network: :class:`jaxdenoise.unet.UNetConfig` fields to replace.
      train: :class:`jaxdenoise.training.TrainConfig` fields to replace (not ``network``).
      continues: an arm whose run this one goes on with (the same configuration but more
        ``steps``): a longer run of a winner without training its first steps again. Its
        checkpoint and ``run.json`` are copied into this arm's folder before the first run, so
        the longer run is the shorter one's exact continuation (the loop resumes exactly).
    """

    name: str
    changed: str
    network: dict = field(default_factory=dict)
    train: dict = field(default_factory=dict)
    continues: str | None = None


# The bundled network's head blend (1-4-pass means, 1-5 bilateral passes); the crease winner's
# network (blend_only_clean_noise, its long run and the stages from that), and what those stages
# change in training.
_BLEND = {"filter_blend": 4, "blend_bilateral": 5}
_BLEND_NOISE = {**_BLEND, "noise_channel": True, "in_features": 7}
_BLEND_ONLY_NOISE = {**_BLEND_NOISE, "head_output": "blend"}
# Arm 7's batch: four quarter-size patches per step from a pool of 8, a quarter of the loss faces
# each, so a step sees several meshes and the same number of loss faces.
_BATCH4 = {"batch": 4, "patch_faces": PATCH_FACES // 4, "sampled_faces": SAMPLED_FACES // 4, "pool_size": 8}
# The long runs' schedule (the bundled lineage's): 20,000 steps, cosine from 1e-3 to 1e-5.
_LONG_RUN = {"clean_fraction": 1 / 6, "steps": 20_000, "schedule": "cosine", "validation_every": 1_000}
_STAGE_FROM_20K = {"clean_fraction": 1 / 6, "steps": 2_000, "schedule": "cosine", "learning_rate": 3e-4,
                   "validation_every": 500, "example_seed": 1,
                   "init_from": "experiments/checkpoints/research/blend_only_clean_noise_20k/model.msgpack"}
# A 1,000-step stage of the channel network (blend_clean_noise_20k) on the lineage's restart.
_STAGE_FROM_CHANNEL = {**_STAGE_FROM_20K, "steps": 1_000, "validation_every": 250,
                       "init_from": "experiments/checkpoints/research/blend_clean_noise_20k/model.msgpack"}


# Ordered by what each is expected to tell: the queue runs them in this order.
ARMS = (
    Arm("reference", "nothing: the principal-axis network, He-initialised, trained from scratch"),
    Arm("bilateral_edges", "level-0 assignments also get |n_i - n_j|^2 and |p_i - p_j|^2 in local spacings "
        "(UNetConfig.edge_inputs='bilateral', beyond the paper)", network={"edge_inputs": "bilateral"}),
    Arm("reference_init_zero_bias", "the reference's N(0, 0.05) weights with every bias and assignment constant "
        "started at zero, against He", network={"weight_init": "reference", "bias_init": "zero"}),
    Arm("strong_noise", "training noise up to 0.6 mean edge lengths (0.45 and 0.6 beside n1-n3) and a tenth of "
        "the fresh examples impulsive", train={"train_strengths": (0.45, 0.6), "impulsive_fraction": 0.1}),
    Arm("clean_mix", "a sixth of the training examples noise-free (clean_fraction=1/6)",
        train={"clean_fraction": 1 / 6}),
    Arm("architecture9", "positions to the assignment only, as offsets in local spacings (pooled ones at levels "
        "1-2); weight matrices see normals only (UNetConfig.positions='assignment')",
        network={"positions": "assignment"}),
    Arm("batch4", "four 1,250-face patches per step from the pool of 8, 500 loss faces each (TrainConfig.batch=4): "
        "the same faces per step, one new patch per step as in the reference",
        train=_BATCH4),
    Arm("fixed_pool", "a fixed pool of 64 examples, never refreshed, against a fresh example every step",
        train={"pool_size": 64, "refresh_every": 10**9}),
    Arm("he_zero_bias", "He weights with every bias and assignment constant started at zero",
        network={"bias_init": "zero"}),
    Arm("cascade", "a second network of the family, from scratch, trained on what the reference arm's model and "
        "the vertex update make of each example (TrainConfig.cascade_from, beyond the paper)",
        train={"cascade_from": REFERENCE_MODEL}),
    # The two changes that helped something at 1,500 steps, together.
    Arm("clean_architecture9", "architecture9 and clean_mix together: positions to the assignment only, and a "
        "sixth of the training examples noise-free", network={"positions": "assignment"},
        train={"clean_fraction": 1 / 6}),
    # The clean crease error stays at 17.5-19.8 degrees in every arm above, while the bundled model,
    # whose head blends the noisy normal with filtered ones, reaches 5.6-7.3: does the blend do it?
    Arm("blend", "the bundled model's head blend from step 0: a learned per-face blend of the noisy normal, its "
        "1-4-pass means and 1-5 bilateral passes (UNetConfig.filter_blend=4, blend_bilateral=5, beyond the paper)",
        network=_BLEND),
    Arm("blend_clean", "blend and clean_mix together: with the noisy normal among the blend's bases, clean "
        "examples can teach the head to keep it", network=_BLEND,
        train={"clean_fraction": 1 / 6}),
    # blend_clean still blurs clean creases by 8 degrees: is it the head's free output that does?
    Arm("blend_only_clean", "blend_clean with a head that outputs the blend alone, started at the noisy normal "
        "(UNetConfig.head_output='blend', beyond the paper): it can only weigh filtered normals",
        network={**_BLEND, "head_output": "blend"}, train={"clean_fraction": 1 / 6}),
    # At the constant rate one checkpoint's crease error swings by degrees: does a decaying rate settle it?
    Arm("blend_clean_cosine", "blend_clean with the rate cosine-decayed from 1e-3 to 1e-5 over the run (the bundled "
        "lineage's schedule) against constant", network=_BLEND,
        train={"clean_fraction": 1 / 6, "schedule": "cosine"}),
    Arm("crease_faces", "four fifths of the loss faces next to creases (sharp_fraction=0.8) against a half",
        train={"sharp_fraction": 0.8}),
    Arm("coarse_mix", "a quarter of the training examples on coarse versions of their meshes (a quarter of the "
        "faces, by quadric decimation; TrainConfig.coarse_fraction, beyond the paper)",
        train={"coarse_fraction": 0.25, "coarse_ratio": 0.25}),
    # The longer run the protocol promotes a winner to.
    Arm("blend_clean_3000", "blend_clean run on to 3,000 steps (continuing its 1,500-step run)",
        network=_BLEND, train={"clean_fraction": 1 / 6, "steps": 2 * STEPS},
        continues="blend_clean"),
    # Arms 2 and 3 changed nothing without the blend; with it, the assignment's view of normal
    # differences or of offsets could be what lets the head tell a clean crease from noise.
    Arm("blend_clean_bilateral", "blend_clean with bilateral_edges' level-0 edge inputs (|n_i - n_j|^2, "
        "|p_i - p_j|^2 in local spacings)", network={**_BLEND, "edge_inputs": "bilateral"},
        train={"clean_fraction": 1 / 6}),
    Arm("blend_clean_architecture9", "blend_clean with architecture9's positions (to the assignment only, as "
        "offsets in local spacings)", network={**_BLEND, "positions": "assignment"},
        train={"clean_fraction": 1 / 6}),
    # Clean examples teach a network that cannot tell clean from noisy input to blur a little of
    # both: told the input's noise level, it need not.
    Arm("blend_clean_noise", "blend_clean with the noise channel: the input's estimated noise level as one more "
        "input on every face (UNetConfig.noise_channel, beyond the paper)",
        network=_BLEND_NOISE, train={"clean_fraction": 1 / 6}),
    Arm("blend_only_clean_noise", "blend_only_clean with the noise channel: a head that starts as the identity, "
        "told when the input is clean", network=_BLEND_ONLY_NOISE, train={"clean_fraction": 1 / 6}),
    # The long run the protocol promotes the winner to: longer than a session, so its checkpoint is
    # committed as it goes and a later session resumes it exactly.
    Arm("blend_only_clean_noise_20k", "blend_only_clean_noise for 20,000 steps, the rate cosine-decayed from 1e-3 "
        "to 1e-5 (the bundled lineage's schedule), validated every 1,000 steps", network=_BLEND_ONLY_NOISE,
        train=_LONG_RUN),
    # At 20k steps that run matches the bundled model at n1-n2, not at n3, where it is worse than
    # its own best basis (blend_bases.json) and better when told a lower level than the input's:
    # at the top of its training range the noise channel leads it astray. Two stages from it at
    # equal steps: the lineage's restart alone, and with noise beyond n3 in the mix.
    Arm("blend_only_clean_noise_20k_stage", "blend_only_clean_noise_20k's parameters trained 2,000 steps more on "
        "new examples, the rate restarted at 3e-4 and cosine-decayed to 3e-6 (the lineage's next stage)",
        network=_BLEND_ONLY_NOISE, train=_STAGE_FROM_20K),
    Arm("blend_only_clean_noise_20k_stage_strong", "blend_only_clean_noise_20k_stage with training noise up to 0.6 "
        "mean edge lengths (0.45 and 0.6 beside n1-n3), so n3 lies inside the noise channel's training range",
        network=_BLEND_ONLY_NOISE, train={**_STAGE_FROM_20K, "train_strengths": (0.45, 0.6)}),
    # Neither stage closes n3: the channel's top was learnt last. From scratch, against
    # blend_only_clean_noise at equal steps: strong noise in the mix from step 0. (The arms
    # blend_identity_clean_noise and blend_only_clean_noise_sees_bases, with the network options
    # they tried, last lived at af8b503: FINDINGS, "Archived".)
    Arm("blend_only_clean_noise_strong", "blend_only_clean_noise with training noise up to 0.6 mean edge lengths "
        "(0.45 and 0.6 beside n1-n3) from step 0, so n3 lies inside the noise channel's training range",
        network=_BLEND_ONLY_NOISE, train={"clean_fraction": 1 / 6, "train_strengths": (0.45, 0.6)}),
    # It loses at n3, and so does a free head started as the identity
    # (validation_levels_research_heads.json). The bundled lineage, better at n3, trained on
    # 20,000-face patches: does n3 want the context?
    Arm("blend_only_clean_noise_20k_stage_big", "blend_only_clean_noise_20k_stage on 20,000-face patches (the "
        "bundled lineage's), the same 2,000 loss faces: four times the context per step, not more loss faces",
        network=_BLEND_ONLY_NOISE, train={**_STAGE_FROM_20K, "patch_faces": 20_000}),
    # The long run's n3 moved 0.23 in 18,500 steps while its n1 and n2 moved 0.5 and 1.1; the
    # lineage's plain network kept n3 two degrees above n1 all along (validation_levels_lineage).
    # Its control at equal steps: the same long run of blend_clean, which has neither the noise
    # channel nor the blend-only head (a later session resumes it from its committed checkpoint).
    Arm("blend_clean_20k", "blend_clean for 20,000 steps on blend_only_clean_noise_20k's schedule (cosine from 1e-3 "
        "to 1e-5, validated every 1,000 steps): the long run without the noise channel and the identity start",
        network=_BLEND, train=_LONG_RUN),
    # At 10,000 steps the control is at n3 9.68 where the crease winner ended at 10.02: its design
    # costs n3. The half of it that keeps clean creases is the noise channel (blend_clean_noise's
    # creases 2.84 against blend_clean's 8.23 at 1,500 steps), and a model with the channel improves
    # when run again on its own output (validation_levels_passes.json). So the long run of the
    # free head with the channel, which is the control plus the channel:
    Arm("blend_clean_noise_20k", "blend_clean_noise for 20,000 steps on the long runs' schedule (cosine from 1e-3 "
        "to 1e-5, validated every 1,000 steps): blend_clean_20k with the noise channel, the crease winner's long run "
        "without its blend-only head", network=_BLEND_NOISE, train=_LONG_RUN),
    # Scored on the mesh after the vertex update (what the pipeline keeps), the channel network is
    # behind the bundled model at n2 and n3 (validation_levels_after_update.json); the angle loss
    # scores raw normals, and the paper's Chamfer loss through the update (6.4) lowered the mesh's
    # angular error of the unregistered experiment's model too (4.59 against 4.71 degrees). A
    # stage of each loss from the channel network, on the same examples:
    Arm("blend_clean_noise_20k_stage", "blend_clean_noise_20k's parameters trained 1,000 steps more on new examples, "
        "the rate restarted at 3e-4 and cosine-decayed (the angle loss): the Chamfer stage's control",
        network=_BLEND_NOISE, train=_STAGE_FROM_CHANNEL),
    Arm("blend_clean_noise_20k_chamfer", "blend_clean_noise_20k_stage with the loss on the mesh that 15 iterations "
        "of the vertex update build from the normals: the Chamfer distance to the example's clean vertices "
        "(paper 6.4, no correspondence used), backpropagated through the update",
        network=_BLEND_NOISE, train={**_STAGE_FROM_CHANNEL, "loss": "chamfer", "chamfer_target": "vertices",
                                     "vertex_iterations": 15}),
    # Neither loss takes the 5,000-face family past the bundled model at n2-n3 after the update;
    # the bundled lineage trained on 20,000-face patches. The channel network's long run on them
    # (about four times the cost per step here: a run over several sessions, resumed exactly):
    Arm("blend_clean_noise_20k_big", "blend_clean_noise_20k on 20,000-face patches (the bundled lineage's), the "
        "same 2,000 loss faces and schedule", network=_BLEND_NOISE, train={**_LONG_RUN, "patch_faces": 20_000}),
    # With the refinement, the default's gap to the bars lies on the five organic test meshes,
    # where it is level with bilateral filtering, not on CAD (bar_gap.json); half of every
    # step's loss faces sit next to creases, and four fifths there cost the reference arm 0.76
    # of validation (crease_faces). So the channel network with its loss faces drawn uniformly:
    Arm("blend_clean_noise_uniform_faces", "blend_clean_noise with the loss faces drawn uniformly over the patch "
        "(sharp_fraction=0) against half of them next to creases", network=_BLEND_NOISE,
        train={"clean_fraction": 1 / 6, "sharp_fraction": 0.0}),
    # A candidate better on every training measure lost on the test set
    # (routing_quality_low_big): a fit to the training meshes, not to meshes. Arm 7's gradient
    # diversity, tried on the reference network only (batch4), on the channel network:
    Arm("blend_clean_noise_batch4", "blend_clean_noise with batch4's four 1,250-face patches per step from the "
        "pool of 8, 500 loss faces each: the same faces per step from several meshes", network=_BLEND_NOISE,
        train={"clean_fraction": 1 / 6, **_BATCH4}),
    # It leads at 1,500 steps on every held-back mesh and level (validation_levels_batch4): the
    # long run of its control, blend_clean_noise_20k, with the batch (over several sessions,
    # resumed exactly from its committed state).
    Arm("blend_clean_noise_batch4_20k", "blend_clean_noise_20k with blend_clean_noise_batch4's four 1,250-face "
        "patches per step (500 loss faces each) on the same schedule", network=_BLEND_NOISE,
        train={**_LONG_RUN, **_BATCH4}),
    # It ends level with its control (validation_levels_batch4_20k): the batch reached the same
    # endpoint sooner. Four meshes per step average out more of each step's noise, which is what
    # lets a larger step pay; the batch at twice the rate, against the batch at 1,500 steps:
    Arm("blend_clean_noise_batch4_rate2", "blend_clean_noise_batch4 at twice the learning rate (2e-3, constant): "
        "the same examples and loss faces in the same order", network=_BLEND_NOISE,
        train={"clean_fraction": 1 / 6, **_BATCH4, "learning_rate": 2e-3}),
    # Five long runs end within 0.29 of one another: training levers change the speed, not the
    # endpoint, so the next lever is what a layer can express. FeaSt's softmax runs over matrices,
    # so no logit can make a neighbour count less in the mean, which is what a bilateral filter
    # does across a crease; bilateral_edges gave the logits its inputs and changed nothing.
    Arm("blend_clean_noise_neighbour_weights", "blend_clean_noise with the level-0 means weighted per matrix by "
        "exp(-g r_m . (|n_i - n_j|^2, |p_i - p_j|^2 in spacings)), normalised over the neighbours, r learned from 0 "
        "(UNetConfig.neighbour_weights='bilateral', beyond the paper)",
        network={**_BLEND_NOISE, "neighbour_weights": "bilateral"}, train={"clean_fraction": 1 / 6}),
    # Its lead over the control is not the weights': with its learned r set to zero it scores the
    # same to 0.04 on every held-back pair (validation_levels_neighbour_weights.json), and r moved
    # at most 0.23 in 1,500 steps. Started at zero, the layer did not find range filtering here; started
    # with it (from a plain mean to twice the tuned bilateral strength over the matrices), does the
    # network keep and use it?
    Arm("blend_clean_noise_neighbour_spread", "blend_clean_noise_neighbour_weights with the matrices' range "
        "coefficients started spread from 0 to twice the tuned bilateral filter's (UNetConfig.neighbour_start="
        "'spread')", network={**_BLEND_NOISE, "neighbour_weights": "bilateral", "neighbour_start": "spread"},
        train={"clean_fraction": 1 / 6}),
    # In the blend network the head picks among fixed filtered normals, so what a convolution's
    # neighbourhood is may barely reach the output. In the reference network (no blend) the
    # convolutions make the normal itself: the same start there, against the reference arm.
    Arm("reference_neighbour_spread", "the reference with the level-0 neighbour weights started spread "
        "(UNetConfig.neighbour_weights='bilateral', neighbour_start='spread')",
        network={"neighbour_weights": "bilateral", "neighbour_start": "spread"}),
    # There the weights do the work (validation_levels_reference_neighbours.json: set to a plain
    # mean, the arm falls behind the reference). Against the blend: the network without it, with
    # blend_clean_noise's channel and clean examples, so the two ways of keeping creases (convolutions
    # that filter as bilateral filtering does, a head that picks filtered normals) meet on equal terms.
    Arm("clean_noise_neighbour_spread", "reference_neighbour_spread with blend_clean_noise's noise channel and "
        "clean sixth, no blend: against blend_clean_noise",
        network={"noise_channel": True, "in_features": 7, "neighbour_weights": "bilateral",
                 "neighbour_start": "spread"}, train={"clean_fraction": 1 / 6}),
    # In the blend network r started at zero barely moved, but there the weights had no use. Where
    # they have one, does a network started at the paper's layer find them?
    Arm("clean_noise_neighbour_weights", "clean_noise_neighbour_spread with r started at zero (the paper's layer)",
        network={"noise_channel": True, "in_features": 7, "neighbour_weights": "bilateral"},
        train={"clean_fraction": 1 / 6}),
)
ARM_NAMES = tuple(arm.name for arm in ARMS)


def arm_named(name: str) -> Arm:
    for arm in ARMS:
        if arm.name == name:
            return arm
    raise ValueError(f"unknown arm {name!r}; the arms are {', '.join(ARM_NAMES)}")


def base_config() -> ExperimentConfig:
    """Stage ``he_init`` of the bundled model's lineage (CNR training meshes, three held back,
    half the loss faces near creases, Adam at 1e-3), with the bundled network without its blend
    (the plain principal-axis network that stage trained), cut to ``STEPS`` steps on
    ``PATCH_FACES``-face patches. The validation meshes keep the stage's 20,000-face patches."""
    stage = bundled.stage_config("he_init")
    network = bundled.NETWORK.replace(filter_blend=0, blend_bilateral=0)
    return stage.replace_train(steps=STEPS, patch_faces=PATCH_FACES, sampled_faces=SAMPLED_FACES,
                               validation_every=VALIDATE_EVERY, network=network, init_from=None,
                               checkpoint_every_s=120.0)


def arm_config(arm: Arm, base: ExperimentConfig) -> ExperimentConfig:
    """``base`` with the arm's changes."""
    known = {f.name for f in dataclasses.fields(training.TrainConfig)} - {"network"}
    unknown = sorted(set(arm.train) - known)
    if unknown:
        raise ValueError(f"arm {arm.name}: unknown or misplaced training fields {', '.join(unknown)}")
    network = base.train.network.replace(**arm.network)
    train = dict(arm.train)
    for key in ("cascade_from", "init_from"):
        if train.get(key) and not os.path.isabs(train[key]):
            # A file of this checkout, named from the working folder (the plain relative path when the
            # command runs at the checkout's root, as the queue does, so a resumed run names it alike).
            train[key] = os.path.relpath(REPO / train[key])
    return base.replace_train(network=network, **train)


def arm_folder(root: Path, name: str) -> Path:
    return root / "experiments" / "checkpoints" / "research" / name


def results_path(root: Path) -> Path:
    return root / "benchmarks" / "results" / f"{RESULTS_NAME}.json"


def _data_root(config: ExperimentConfig) -> ExperimentConfig:
    """A relative ``data`` folder read from the repository root, wherever the program runs."""
    if config.data is not None and not Path(config.data).is_absolute():
        config = config.replace(data=str((REPO / config.data).resolve()))
    return config


def cad_meshes(meshes) -> list:
    """The training meshes of category ``cad`` (MANIFEST.tsv, or the procedural name)."""
    return [m for m in meshes if m.category == "cad"]


def arm_rows(arm: Arm, history: list, creases: dict, wall_s: float, steps: int,
             unregistered: bool = False, timed_steps: int | None = None) -> list[dict]:
    """The arm's rows: validation by step, training loss per window, the crease error per mesh and
    on average, the wall time. ``unregistered``: the arm's loss is a Chamfer distance.
    ``timed_steps``: the steps ``wall_s`` covers (default ``steps``); a session stopped at a
    checkpoint leaves no time behind, so a resumed run's wall time covers fewer steps than it has."""
    common = {"arm": arm.name, "changed": arm.changed}
    # A Chamfer arm validates by its loss, in units of the bounding-box diagonal.
    metric, unit = ("validation_chamfer", "bbox_diagonal") if unregistered else ("validation_deg", "deg")
    rows = [{"metric": metric, "value": h["validation"], "unit": unit, "step": h["step"], **common}
            for h in history if "validation" in h]
    window = VALIDATE_EVERY
    for end in range(window, steps + 1, window):
        losses = [h["loss"] for h in history if end - window < h["step"] <= end]
        if losses:
            rows.append({"metric": "train_loss_chamfer" if unregistered else "train_loss_deg",
                         "value": sum(losses) / len(losses), "unit": unit, "step": end, "window": window, **common})
    for name, errors in creases.items():
        # A mesh with no face next to a crease has no crease error: None, which JSON can hold.
        rows.append({"metric": "crease_error_clean_cad_deg",
                     "value": None if math.isnan(errors["near"]) else errors["near"], "unit": "deg", "mesh": name,
                     "faces": errors["faces"], "crease_faces": errors["crease_faces"], **common})
        rows.append({"metric": "clean_cad_away_from_creases_deg", "value": errors["away"], "unit": "deg",
                     "mesh": name, "faces": errors["faces"], **common})
    for key, metric in (("near", "crease_error_clean_cad_deg"), ("away", "clean_cad_away_from_creases_deg")):
        values = evaluation.crease_part_values(creases, key)
        if values:
            rows.append({"metric": metric, "value": sum(values) / len(values), "unit": "deg", "mesh": "mean",
                         "meshes": len(values), **common})
    rows.append({"metric": "wall_s", "value": wall_s, "unit": "s", "steps": steps,
                 "timed_steps": steps if timed_steps is None else timed_steps, **common})
    return rows


def _crease_means(creases: dict) -> dict:
    """``{"near", "away"}``: the means over the meshes of each part (None where no mesh has one)."""
    return {key: (sum(v) / len(v) if (v := evaluation.crease_part_values(creases, key)) else None)
            for key in ("near", "away")}


def crease_step_rows(arm: Arm, by_step: dict, steps: int) -> list[dict]:
    """The clean CAD crease error (and away from creases) at each scored step, then their mean
    over the second half of the run (steps past ``steps / 2``): the figure to compare arms by,
    steadier than the value at the last step alone."""
    common = {"arm": arm.name, "changed": arm.changed}
    rows = []
    for step, means in sorted(by_step.items(), key=lambda item: int(item[0])):
        for key, metric in (("near", "crease_error_by_step_deg"), ("away", "clean_cad_away_by_step_deg")):
            rows.append({"metric": metric, "value": means[key], "unit": "deg", "mesh": "mean", "step": int(step),
                         **common})
    late = [m["near"] for step, m in by_step.items() if int(step) > steps / 2 and m["near"] is not None]
    if late:
        rows.append({"metric": "crease_error_late_mean_deg", "value": sum(late) / len(late), "unit": "deg",
                     "mesh": "mean", "steps_averaged": sorted(int(s) for s in by_step if int(s) > steps / 2),
                     **common})
    return rows


# What the cascade is weighed against: the first stage alone, then with the hand-made refinement
# it would replace, then with the second stage (and its vertex update) instead.
CASCADE_PIPELINES = ("first stage", "first stage + adaptive refinement", "first stage + second stage")


def cascade_rows(arm: Arm, config: training.TrainConfig, held_back, first, second, stream=None) -> list[dict]:
    """The face normals' error (degrees, against the clean mesh) on the validation draws after the
    vertex update, for each of :data:`CASCADE_PIPELINES`: rows per mesh and level, then their means.
    Each pipeline sees the draw's faces only (the patch), as the first stage does in training."""
    common = {"arm": arm.name, "changed": arm.changed}
    errors = {name: [] for name in CASCADE_PIPELINES}
    rows = []
    for m, level, noisy, face_ids, _ in examples.validation_draws(held_back, config):
        ids = np.arange(m.n_faces) if face_ids is None else np.asarray(face_ids)
        _, sub_faces, vertex_ids = patches.submesh(m.vertices, m.faces, ids)
        after_first = cascade.first_stage(noisy, m.faces, face_ids, first)
        refined = after_first.copy()
        refined[vertex_ids] = refinement.run("adaptive", after_first[vertex_ids], sub_faces)
        results = {
            "first stage": after_first,
            "first stage + adaptive refinement": refined,
            "first stage + second stage": cascade.first_stage(after_first, m.faces, face_ids, second),
        }
        for name, vertices in results.items():
            value, faces = evaluation.draw_error(m, face_ids, vertices)
            errors[name].append(value)
            rows.append({"metric": "validation_after_update_deg", "value": value, "unit": "deg", "pipeline": name,
                         "mesh": m.name, "level": level, "faces": faces, **common})
    for name, values in errors.items():
        mean = float(np.mean(values))
        print(f"  {name}: {mean:.2f} deg after the vertex update", file=stream or sys.stdout, flush=True)
        rows.append({"metric": "validation_after_update_deg", "value": mean, "unit": "deg", "pipeline": name,
                     "mesh": "mean", "examples": len(values), **common})
    return rows


def after_update_rows(arm: Arm, config: training.TrainConfig, held_back, model, stream=None) -> list[dict]:
    """The face normals' error (degrees, against the clean mesh) on the validation draws after the
    model's network and vertex update, the mesh the pipeline keeps before its refinement: per mesh
    and level, then per level, then over every draw (what compares an angle arm with a Chamfer one)."""
    common = {"arm": arm.name, "changed": arm.changed, "pipeline": "model"}
    rows, by_level = [], {}
    for draw in evaluation.errors_after_stages(held_back, config, [model]):
        (value,) = draw["values"]
        by_level.setdefault(draw["level"], []).append(value)
        rows.append({"metric": "validation_after_update_deg", "value": value, "unit": "deg", "mesh": draw["mesh"],
                     "level": draw["level"], "faces": draw["faces"], **common})
    for level, values in by_level.items():
        rows.append({"metric": "validation_after_update_deg", "value": float(np.mean(values)), "unit": "deg",
                     "mesh": "mean", "level": level, "examples": len(values), **common})
    every = [v for values in by_level.values() for v in values]
    if every:
        rows.append({"metric": "validation_after_update_deg", "value": float(np.mean(every)), "unit": "deg",
                     "mesh": "mean", "level": "all", "examples": len(every), **common})
        print("  after the vertex update: " + " ".join(f"{level} {np.mean(v):.2f}" for level, v in by_level.items()),
              file=stream or sys.stdout, flush=True)
    return rows


def machine() -> dict:
    """What the results file says of the machine (the benchmarks' fields, which the summary reads)."""
    import jax

    info = {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
            "cpus": os.cpu_count(), "python": sys.version.split()[0], "jax": jax.__version__,
            "jax_backend": jax.default_backend(),
            "load_average_1_5_15min": [round(x, 2) for x in os.getloadavg()]}
    try:
        with open("/proc/cpuinfo") as f:
            info["cpu_model"] = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return info


def _write_atomic(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def record(path: Path, rows: list[dict], arm: str, base: dict) -> None:
    """Replaces ``arm``'s rows of the results file at ``path`` with ``rows``, keeping the others."""
    kept = []
    if path.is_file():
        kept = [r for r in json.loads(path.read_text())["rows"] if r.get("arm") != arm]
    payload = {"machine": machine(), "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
               "command": "python -m experiments.research", "base": base, "rows": kept + rows}
    _write_atomic(path, json.dumps(payload, indent=2) + "\n")


def run_arm(arm: Arm, base: ExperimentConfig, root: Path, stream=None) -> list[dict]:
    """Trains (or resumes) one arm, scores it, writes its files and rows; returns the rows."""
    stream = sys.stdout if stream is None else stream
    config = validate(_data_root(arm_config(arm, base)))
    folder = arm_folder(root, arm.name)
    folder.mkdir(parents=True, exist_ok=True)
    if arm.continues is not None and not (folder / "checkpoint.msgpack").is_file():
        _take_over(arm_folder(root, arm.continues), folder)
    train_meshes, _ = _load_training_meshes(config)
    fit, held_back = training.split_validation(train_meshes, config.validation_meshes, config.train.seed)
    print(f"arm {arm.name}: {arm.changed}; {config.train.steps} steps on {len(fit)} meshes, validating on "
          f"{', '.join(m.name for m in held_back) or 'none'}", file=stream, flush=True)
    run_file = folder / "run.json"
    saved = json.loads(run_file.read_text()) if run_file.is_file() else {}
    sessions, by_step = saved.get("sessions", []), saved.get("creases_by_step", {})
    checkpoint = folder / "checkpoint.msgpack"
    done_before = training.read_saved_run(checkpoint).step if checkpoint.is_file() else 0
    first = None if config.train.cascade_from is None else cascade.load_stage(config.train.cascade_from)
    cad = cad_meshes(train_meshes)
    # The clean crease error is scored at every validation too: at one checkpoint it swings by
    # degrees at a constant learning rate, which a single end value would hide.
    scored: dict[int, dict] = {}
    scoring_seconds = 0.0

    def score_creases(step: int, params) -> None:
        nonlocal scoring_seconds
        start = time.perf_counter()
        scored[step] = evaluation.crease_errors(params, config.train.network, cad, evaluation.CREASE_DEGREES,
                                               first_stage=first)
        by_step[str(step)] = _crease_means(scored[step])
        scoring_seconds += time.perf_counter() - start

    result = training.train(config.train, fit, held_back, folder, stream=stream, on_validation=score_creases)
    if result.state.step not in scored:  # no validation meshes: score the end alone
        score_creases(result.state.step, result.params)
    creases = scored[result.state.step]
    seconds = result.seconds - scoring_seconds  # the training's wall time, as arms before this had
    weights.save_model(folder / "model.msgpack", result.params, config.train.network)
    _write_atomic(folder / "history.json", json.dumps(result.history) + "\n")
    if result.state.step > done_before:
        sessions.append({"from_step": done_before, "to_step": result.state.step, "wall_s": seconds})
    _write_atomic(run_file, json.dumps({"arm": arm.name, "changed": arm.changed, "sessions": sessions,
                                        "creases_by_step": by_step, "config": training.config_to_dict(config)},
                                       indent=2) + "\n")
    for name, errors in creases.items():
        print(f"  clean {name}: near creases {errors['near']:.2f} deg, away {errors['away']:.2f}", file=stream,
              flush=True)
    rows = arm_rows(arm, result.history, creases, sum(s["wall_s"] for s in sessions), result.state.step,
                    config.train.unregistered, timed_steps=sum(s["to_step"] - s["from_step"] for s in sessions))
    rows += crease_step_rows(arm, by_step, result.state.step)
    if first is not None:
        rows += cascade_rows(arm, config.train, held_back, first, (result.params, config.train.network), stream)
    else:
        rows += after_update_rows(arm, config.train, held_back, (result.params, config.train.network), stream)
    record(results_path(root), rows, arm.name, training.config_to_dict(base))
    return rows


def _take_over(parent: Path, folder: Path) -> None:
    """Copies the run state of the arm in ``parent`` into ``folder``, where a longer arm goes on."""
    checkpoint = parent / "checkpoint.msgpack"
    if not checkpoint.is_file():
        raise FileNotFoundError(f"{checkpoint} is missing: the arm it continues has not run here (run it first)")
    shutil.copyfile(checkpoint, folder / "checkpoint.msgpack")
    if (parent / "run.json").is_file():
        shutil.copyfile(parent / "run.json", folder / "run.json")


def _load_training_meshes(config: ExperimentConfig):
    from experiments.synthetic import load_data

    return load_data(config)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m experiments.research", description=__doc__.split("\n\n")[0])
    parser.add_argument("arms", nargs="*", help="arms to run, in order (see --list)")
    parser.add_argument("--all", action="store_true", help="every arm, in the order of ARMS")
    parser.add_argument("--list", action="store_true", help="print the arms and stop")
    parser.add_argument("--base", choices=("research", "test"), default="research",
                        help="the base configuration: research (base_config) or test (the tiny test config)")
    parser.add_argument("--root", type=Path, default=REPO,
                        help="where checkpoints and results are written (default: this checkout)")
    parser.add_argument("--set", action="append", default=[], metavar="PATH=VALUE",
                        help="change a field of the base configuration, e.g. train.steps=3000 (repeatable)")
    args = parser.parse_args(argv)
    if args.list:
        for arm in ARMS:
            print(f"{arm.name:24s} {arm.changed}")
        return 0
    names = list(ARM_NAMES) if args.all else args.arms
    if not names:
        parser.error("name at least one arm, or --all")
    try:
        arms = [arm_named(name) for name in names]
        base = base_config() if args.base == "research" else get_config("test")
        base = override_all(base, args.set)
    except ValueError as error:
        parser.error(str(error))
    pipeline.enable_compilation_cache()
    for arm in arms:
        start = time.perf_counter()
        run_arm(arm, base, args.root)
        print(f"arm {arm.name} done in {time.perf_counter() - start:.0f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
