"""What decides a training run: :class:`TrainConfig`, hashable and JSON-able."""

from __future__ import annotations

import dataclasses
import json
import math
import numbers
from dataclasses import dataclass

from jaxdenoise import chamfer, implicit_update, noise, unet, vertex_update

LOSSES = ("angle", "chamfer", "chamfer_multiscale")


@dataclass(frozen=True)
class TrainConfig:
    """Everything that decides a training run (hashable, JSON-able through :func:`config_to_dict`).

    Attributes:
      steps: optimiser steps in all (reference: 20,000).
      learning_rate: Adam's step size (paper: 1e-3).
      schedule: ``"constant"`` (the paper) or ``"cosine"``: decays from ``learning_rate`` to
        ``learning_rate * final_learning_rate_fraction`` over ``steps``.
      patch_faces: meshes above this many faces give a breadth-first patch of this size per
        example (reference: 20,000).
      sampled_faces: faces whose angle enters the loss each step (reference: 4,000, paper 10k).
      sharp_fraction: the share of the sampled faces drawn from faces near sharp features (a
        deviation from the paper, which samples uniformly; 0 by default): faces whose clean
        normal differs by more than ``sharp_angle`` degrees from a facet-graph neighbour's. The
        rest are drawn uniformly: the network learns these faces last, and they carry most of
        its error (experiments/FINDINGS.md).
      sharp_angle: the angle, in degrees, that makes a face sharp for ``sharp_fraction``.
      levels: noise levels mixed in training (each example draws one uniformly).
      real_noisy_fraction: where a real noisy file exists for the drawn mesh and level, the share
        of examples that use it rather than fresh noise on the original.
      noise_kind: the model of fresh noise (:func:`jaxdenoise.noise.displacements`).
      frame_sign_flips: for a network in the principal-axis frame, run each step in a random one
        of the four right-handed sign choices of its axes (:func:`jaxdenoise.frame.sign_flip_of`)
        instead of the one the third moments pick. The network then learns every sign choice
        of a shape, which ``DenoiseOptions(frame_averaging="signs")`` averages over; without
        it, it sees each training shape in one sign choice only, and is worse in the others.
      batch: patches per step (:mod:`jaxdenoise.training.batch`): concatenated into one disjoint
        graph per device, the loss the mean angle over all their sampled faces. 1 (the default)
        is the single-example step, unchanged. With ``loss="chamfer"`` the loss is the mean over
        the patches of each one's Chamfer loss. Over several devices or processes the batch is
        split into one equal group per device (:mod:`jaxdenoise.training.distributed`).
      pool_size: examples kept ready (see the module docstring).
      refresh_every: steps between two rebuilt pool slots.
      accumulate: examples whose gradients are averaged into one Adam update
        (``optax.MultiSteps``); a step is still one example, so ``steps`` counts examples and
        the run makes ``steps / accumulate`` updates (a cosine schedule spans those). The paper
        updates after every example; one mesh per update makes the gradient as noisy as the
        meshes differ.
      validation_every: steps between two validations (0: only at the end).
      validation_patch_faces: validation meshes above this size are cut to one fixed patch.
      checkpoint_every_s: seconds between two checkpoints (and one at the end).
      log_every: steps between two progress lines when stdout is not a terminal.
      seed: seeds the initial parameters, every example and every step, and (through
        ``split_validation``) which meshes are held back.
      example_seed: seeds the examples and the steps instead of ``seed`` where given. A later
        stage started from an earlier one's parameters sets it, so that it sees new patches,
        noise, rotations and loss faces while ``seed`` keeps the same validation meshes.
      graph_kind: ``"extended"`` (paper 5.1) or ``"dual"``.
      network: the U-Net's configuration (:class:`jaxdenoise.unet.UNetConfig`).
      loss: ``"angle"`` (paper 6.2, registered data), ``"chamfer"`` (paper 6.4: the Chamfer
        distance after the vertex update, against points of the clean surface) or
        ``"chamfer_multiscale"`` (6.4 with the multi-scale heads and update of 6.5; needs
        ``network.multi_scale``).
      chamfer_points: points drawn uniformly by area on the clean (sub)mesh of each example, the
        unregistered ground truth. Their spacing adds about ``0.5 / sqrt(density)`` to the
        accuracy term, so they should outnumber the noisy vertices (a patch of F faces has about
        F / 2 vertices).
      chamfer_target: ``"surface"`` (those points: no vertex shared with the input) or
        ``"vertices"``: the clean vertices of the example's faces, eq. 7-8's V as the paper
        trains (matched by nearest neighbour; the correspondence is never used). With surface
        points the distance from a perfect result to them is not zero but about a third of
        the point spacing on each side, which on the CPU-sized runs is larger than what the
        noise adds, so the loss barely tells good normals from bad; with vertices a perfect
        result scores about zero.
      chamfer_samples: queries per side of the Chamfer distance each step (the authors: 500),
        each matched against every point of the other side.
      vertex_iterations: steps of eq. 6 inside the ``"chamfer"`` loss (paper 6.3: 60).
      multiscale_iterations: steps of eq. 10 per level, coarsest first, inside the
        ``"chamfer_multiscale"`` loss (paper 7.4: 80, 20, 20).
      vertex_solver: the vertex update inside the ``"chamfer"`` loss: ``"scan"`` (eq. 6 unrolled,
        the paper) or ``"implicit"`` (:mod:`jaxdenoise.implicit_update`, differentiated implicitly).
      implicit_strength: the proximal weight of the implicit solve.
      init_from: a checkpoint or model file whose parameters start a new run (fine-tuning);
        ignored when the work folder holds a checkpoint to resume.
      clean_fraction: the share of training examples whose input is the clean mesh itself (no
        noise; not in the paper), so that the network learns to leave a clean crease as it is.
        Validation is unchanged. 0 by default.
      train_strengths: noise strengths in mean edge lengths (e.g. 0.45, 0.6), drawn as fresh
        noise beside ``levels`` (each example draws one of ``levels + train_strengths``
        uniformly) for training only; validation stays on ``levels``. Empty by default.
      impulsive_fraction: the share of fresh-noise training examples drawn as impulsive noise
        instead (``noise_kind="impulsive"`` of :func:`jaxdenoise.noise.displacements`: a tenth of
        the vertices moved, at the drawn strength). 0 by default.
      cascade_from: a model file whose network and vertex update first denoise every example's
        input (training and validation), so that this run trains the second stage of a cascade
        (:mod:`jaxdenoise.training.cascade`; not in the paper). None by default.
      new_weights_rate: with ``init_from``, the learning rate's multiple for the weights the file
        did not supply (:func:`jaxdenoise.training.graft.supplied_mask`: new layers, the zero-started
        inputs and bases of a wider network), so that a short stage at a rate that keeps the rest
        can still train what it added. 1 by default (one rate for all).
      coarse_fraction: the share of training examples drawn on a coarse version of their mesh
        (:mod:`jaxdenoise.training.coarse`: quadric decimation to ``coarse_ratio`` of its faces,
        fresh noise only, in the coarse mesh's own edge lengths; not in the paper), so that the
        network sees creases a few faces apart, as on coarse CAD parts. 0 by default.
      coarse_ratio: the coarse version's faces as a share of the mesh's (0.25: edges about twice
        as long).
    """

    steps: int = 20_000
    learning_rate: float = 1e-3
    schedule: str = "constant"
    final_learning_rate_fraction: float = 0.01
    patch_faces: int = 20_000
    sampled_faces: int = 4_000
    sharp_fraction: float = 0.0
    sharp_angle: float = 20.0
    levels: tuple[str, ...] = ("n1", "n2", "n3")
    real_noisy_fraction: float = 0.5
    noise_kind: str = "normal"
    batch: int = 1
    pool_size: int = 8
    refresh_every: int = 1
    accumulate: int = 1
    validation_every: int = 500
    validation_patch_faces: int = 20_000
    checkpoint_every_s: float = 300.0
    log_every: int = 25
    seed: int = 0
    example_seed: int | None = None
    graph_kind: str = "extended"
    network: unet.UNetConfig = unet.UNetConfig()
    loss: str = "angle"
    chamfer_points: int = 16_384
    chamfer_target: str = "surface"
    chamfer_samples: int = chamfer.DEFAULT_SAMPLES
    vertex_iterations: int = vertex_update.DEFAULT_ITERATIONS
    multiscale_iterations: tuple[int, ...] = vertex_update.DEFAULT_MULTISCALE_ITERATIONS
    init_from: str | None = None
    vertex_solver: str = "scan"
    implicit_strength: float = implicit_update.DEFAULT_STRENGTH
    frame_sign_flips: bool = False
    clean_fraction: float = 0.0
    train_strengths: tuple[float, ...] = ()
    impulsive_fraction: float = 0.0
    cascade_from: str | None = None
    coarse_fraction: float = 0.0
    coarse_ratio: float = 0.25
    new_weights_rate: float = 1.0

    def __post_init__(self):
        for name in ("clean_fraction", "impulsive_fraction", "coarse_fraction"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Real) or not 0.0 <= value <= 1.0:
                raise ValueError(f"{name} must be a share in [0, 1], got {value!r}")
        for strength in self.train_strengths:
            if isinstance(strength, bool) or not isinstance(strength, numbers.Real) or not 0.0 < strength <= 2.0:
                raise ValueError(f"train_strengths must hold noise strengths in (0, 2] mean edge lengths, got "
                                 f"{strength!r} in {self.train_strengths}")
        if isinstance(self.coarse_ratio, bool) or not isinstance(self.coarse_ratio, numbers.Real) \
                or not 0.0 < self.coarse_ratio < 1.0:
            raise ValueError(f"coarse_ratio must be a share of the faces in (0, 1), got {self.coarse_ratio!r}")
        rate = self.new_weights_rate
        if isinstance(rate, bool) or not isinstance(rate, numbers.Real) or not (math.isfinite(rate) and rate > 0):
            raise ValueError(f"new_weights_rate must be a finite multiple > 0 of the learning rate, got {rate!r}")
        if rate != 1.0 and not self.init_from:
            raise ValueError(f"new_weights_rate={rate} speeds up the weights init_from does not supply, but "
                             f"init_from is not set: there are no new weights to tell apart")
        if self.cascade_from is not None and not (isinstance(self.cascade_from, str) and self.cascade_from):
            raise ValueError(f"cascade_from must name a model file, got {self.cascade_from!r}")
        if self.cascade_from is not None and self.unregistered:
            raise ValueError("cascade_from is implemented for the angle loss only")
        if not isinstance(self.frame_sign_flips, bool):
            raise ValueError(f"frame_sign_flips must be True or False, got {self.frame_sign_flips!r}")
        if self.frame_sign_flips and self.network.frame != "principal_axes":
            raise ValueError(f"frame_sign_flips flips the principal axes: it needs network.frame='principal_axes', "
                             f"got {self.network.frame!r}")
        if self.frame_sign_flips and self.unregistered:
            raise ValueError("frame_sign_flips is implemented for the angle loss only")
        if isinstance(self.batch, bool) or not isinstance(self.batch, numbers.Integral) or self.batch < 1:
            raise ValueError(f"batch must be a whole number of patches >= 1, got {self.batch!r}")
        if self.batch > 1 and self.loss == "chamfer_multiscale":
            raise ValueError(f"batch={self.batch}: batches are implemented for loss='angle' and 'chamfer', not "
                             f"{self.loss!r} (the multi-scale heads train one example per step)")
        if self.accumulate < 1:
            raise ValueError(f"accumulate must be at least 1 example per update, got {self.accumulate}")
        if self.chamfer_target not in ("surface", "vertices"):
            raise ValueError(f"chamfer_target must be 'surface' or 'vertices', got {self.chamfer_target!r}")
        if self.schedule not in ("constant", "cosine"):
            raise ValueError(f"schedule must be 'constant' or 'cosine', got {self.schedule!r}")
        if self.noise_kind not in noise.KINDS:
            raise ValueError(f"unknown noise_kind {self.noise_kind!r}; expected one of {', '.join(noise.KINDS)}")
        if self.vertex_solver not in ("scan", "implicit"):
            raise ValueError(f"vertex_solver must be 'scan' or 'implicit', got {self.vertex_solver!r}")
        if self.vertex_solver == "implicit" and self.loss != "chamfer":
            raise ValueError("vertex_solver='implicit' is implemented for loss='chamfer' only")
        if not 0.0 <= self.sharp_fraction <= 1.0:
            raise ValueError(f"sharp_fraction must lie in [0, 1], got {self.sharp_fraction}")
        if not 0.0 <= self.sharp_angle < 180.0:
            raise ValueError(f"sharp_angle must lie in [0, 180) degrees, got {self.sharp_angle}")
        for name in ("seed", "example_seed"):
            value = getattr(self, name)
            if value is not None and not (isinstance(value, numbers.Integral) and value >= 0):
                raise ValueError(f"{name} must be a non-negative integer, got {value!r}")
        if self.loss not in LOSSES:
            raise ValueError(f"unknown loss {self.loss!r}; expected one of {', '.join(LOSSES)}")
        if self.loss == "chamfer_multiscale" and not self.network.multi_scale:
            raise ValueError("loss='chamfer_multiscale' needs a network with multi_scale=True")
        if self.loss == "chamfer_multiscale" and len(self.multiscale_iterations) != unet.N_LEVELS:
            raise ValueError(f"multiscale_iterations needs {unet.N_LEVELS} counts, got {self.multiscale_iterations}")

    @property
    def unregistered(self) -> bool:
        """Whether the loss is a Chamfer distance (the examples then carry the arrays it needs)."""
        return self.loss != "angle"

    @property
    def steps_seed(self) -> int:
        """The seed of the examples and of every step's rotation and loss faces."""
        return self.seed if self.example_seed is None else self.example_seed

    def replace(self, **changes) -> "TrainConfig":
        return dataclasses.replace(self, **changes)


def config_to_dict(config) -> dict:
    """A JSON-able dict of a (nested) frozen dataclass config."""
    return json.loads(json.dumps(dataclasses.asdict(config)))


def config_from_dict(fields: dict, source: str = "config") -> TrainConfig:
    """The :class:`TrainConfig` of a saved dict (a checkpoint's); keys it lacks take their
    defaults, the network's retired fields are read by :meth:`jaxdenoise.unet.UNetConfig.from_dict`."""
    fields = dict(fields)
    known = {f.name for f in dataclasses.fields(TrainConfig)}
    unknown = sorted(set(fields) - known)
    if unknown:
        raise ValueError(f"{source} has unknown training options: {', '.join(unknown)}")
    if "network" in fields:
        fields["network"] = unet.UNetConfig.from_dict(fields["network"], source)
    for name in ("levels", "multiscale_iterations", "train_strengths"):
        if name in fields:
            fields[name] = tuple(fields[name])
    return TrainConfig(**fields)
