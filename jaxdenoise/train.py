"""Training the U-Net on (noisy, clean) mesh pairs (paper 6.2; reference.md, "Training").

    TrainingMesh (clean mesh + real noisy versions)
      -> build_example(k): a deterministic draw of mesh, noise level, noise and patch, then
         prepare -> Morton order -> Graclus hierarchy -> features and targets, padded (numpy)
      -> a pool of examples, one slot refreshed every ``refresh_every`` steps
      -> each step: a fresh uniform rotation of features and targets (inside jit), sampled rows,
         the L1 loss on the angle, Adam (optax)

Why a pool of examples works: the facet graph and the Graclus weights of paper eq. 4 depend only
on dot products of normals and on distances, which a rotation keeps, so one hierarchy serves
every rotation of its example and a step only rotates the six input features and the targets.

Exact resume: example k depends only on ``(seed, k)`` and the pool's contents only on the step
count, so a checkpoint needs the parameters, the optimiser state, the step and the state of the
one numpy generator that draws each step's rotation, slot and sampled rows.

Unregistered training (paper 6.4, ``loss="chamfer"``; with the multi-scale heads and update of
6.5, ``loss="chamfer_multiscale"``): an example then also holds the noisy (sub)mesh, padded, and
points drawn uniformly on the clean surface, so the ground truth has no face or vertex in common
with the input. A step rotates features, noisy vertices and those points by the same rotation,
runs the network, moves the noisy vertices with the predicted normals (eq. 6, or eq. 9-10) and
takes the Chamfer distance (eq. 7-8, :mod:`jaxdenoise.chamfer`) to the points, back-propagating
through the vertex update. The clean normals (``Example.targets``) are never read there.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import numbers
import os
import sys
import time
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Callable, NamedTuple, Sequence

import jax
import jax.numpy as jnp
import numpy as np
import optax
import trimesh
from flax import serialization

from jaxdenoise import chamfer, graph, implicit_update, mesh, metrics, noise, patches, unet, vertex_update
from jaxdenoise import frame as frames
from jaxdenoise.facet_graph import facet_graph
from jaxdenoise.pipeline import DenoiseOptions, network_inputs

# --------------------------------------------------------------------------- configuration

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
        rest are drawn uniformly. The network learns these faces last (see
        ``benchmarks/bench_rotation_fit.py``), and they carry most of its error.
      sharp_angle: the angle, in degrees, that makes a face sharp for ``sharp_fraction``.
      levels: noise levels mixed in training (each example draws one uniformly).
      real_noisy_fraction: where a real noisy file exists for the drawn mesh and level, the share
        of examples that use it rather than fresh noise on the original.
      noise_kind: the model of fresh noise (:func:`jaxdenoise.noise.displacements`).
      frame_sign_flips: for a network in the principal-axis frame, run each step in a random one
        of the four right-handed sign choices of its axes (:func:`jaxdenoise.frame.sign_flip_of`)
        instead of the one the third moments pick. The network then learns every sign choice
        of a shape, which ``DenoiseOptions(frame_averaging="signs")`` averages over; without
        it, it sees each training shape in one sign choice only, and is worse in the others
        (``benchmarks/results/inference_options_train_he_blend3.json``).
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
      network: the U-Net's configuration.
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
        noise adds (benchmarks/results/chamfer_floor.json), so the loss barely tells good
        normals from bad; with vertices a perfect result scores about zero.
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

    def __post_init__(self):
        if not isinstance(self.frame_sign_flips, bool):
            raise ValueError(f"frame_sign_flips must be True or False, got {self.frame_sign_flips!r}")
        if self.frame_sign_flips and self.network.frame != "principal_axes":
            raise ValueError(f"frame_sign_flips flips the principal axes: it needs network.frame='principal_axes', "
                             f"got {self.network.frame!r}")
        if self.frame_sign_flips and self.unregistered:
            raise ValueError("frame_sign_flips is implemented for the angle loss only")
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


# --------------------------------------------------------------------------- data


@dataclass
class TrainingMesh:
    """A clean mesh and the real noisy versions of it that exist.

    Attributes:
      name: the mesh's name.
      vertices: ``[n_vertex, 3]`` float64 clean positions (any frame).
      faces: ``[n_face, 3]`` int64.
      noisy: ``{level: [n_vertex, 3]}`` real noisy positions with the same faces (CNR files).
      category: ``"cad"``, ``"smooth"``, ``"detailed"`` or None.
    """

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    noisy: dict = field(default_factory=dict)
    category: str | None = None

    @property
    def n_faces(self) -> int:
        return int(self.faces.shape[0])


def training_mesh(name: str, clean: trimesh.Trimesh, noisy: dict | None = None, category: str | None = None) -> TrainingMesh:
    """A :class:`TrainingMesh` from trimesh objects; ``noisy`` maps levels to meshes sharing faces."""
    faces = np.asarray(clean.faces, dtype=np.int64)
    real = {}
    for level, m in (noisy or {}).items():
        if not np.array_equal(np.asarray(m.faces), faces):
            raise mesh.MeshError(f"{name} {level}: the noisy mesh does not share the original's faces")
        real[level] = np.asarray(m.vertices, dtype=np.float64)
    return TrainingMesh(name, np.asarray(clean.vertices, dtype=np.float64), faces, real, category)


def load_cnr_meshes(root: str | os.PathLike, names: Sequence[str] | None = None) -> list[TrainingMesh]:
    """Every original of ``ROOT/train`` (never ``test``) with its real noisy files, sorted by name."""
    from jaxdenoise.datasets import CNRDataset

    dataset = CNRDataset(root, "train", names=names)
    real: dict[str, dict] = {}
    for pair in dataset:
        real.setdefault(pair.name, {})[pair.level] = pair.noisy
    category = manifest_categories(Path(root))
    return [
        training_mesh(name, dataset.load_original(name), real.get(name), category.get(name))
        for name in sorted(dataset.originals)
    ]


def manifest_categories(root: Path) -> dict[str, str]:
    """``{mesh name: category}`` from ``MANIFEST.tsv`` beside or above ``root``, if there is one."""
    for folder in (root, root.parent):
        manifest = folder / "MANIFEST.tsv"
        if manifest.is_file():
            lines = manifest.read_text().splitlines()
            header = lines[0].split("\t")
            if "path" not in header or "category" not in header:
                return {}
            ip, ic = header.index("path"), header.index("category")
            out = {}
            for line in lines[1:]:
                cells = line.split("\t")
                if len(cells) > max(ip, ic) and "/original/" in cells[ip]:
                    out[Path(cells[ip]).stem] = cells[ic]
            return out
    return {}


def split_validation(meshes: Sequence, count: int, seed: int = 0) -> tuple[list, list]:
    """``(train, validation)``: ``count`` meshes held back, chosen by a seeded shuffle of their
    positions (so a list of their names in the same order splits the same way)."""
    if count <= 0:
        return list(meshes), []
    if count >= len(meshes):
        raise ValueError(f"cannot hold back {count} of {len(meshes)} meshes for validation")
    order = np.random.default_rng([seed, 3]).permutation(len(meshes))
    held = set(order[:count].tolist())
    return [m for i, m in enumerate(meshes) if i not in held], [m for i, m in enumerate(meshes) if i in held]


class Example(NamedTuple):
    """One training (sub)mesh, ready for the network; rotation happens per step, inside jit.

    Attributes:
      features: ``[n_pad, 6]`` float32 unit noisy normal and barycentre (normalised frame).
      targets: ``[n_pad, 3]`` float32 clean unit normals, zero on padding and degenerate faces.
      valid: ``[n_valid]`` int32 rows whose target is defined (what the loss samples from).
      hierarchy: the padded :class:`jaxdenoise.graph.Hierarchy`, as JAX arrays.
      name, level: where the example comes from (``level`` is a CNR level name).
      source: ``"real"`` (a noisy file) or ``"fresh"`` (noise drawn for this example).
      n_faces: real faces in the example.
      unregistered: for the Chamfer losses only (None otherwise), see :class:`Unregistered`.
      crease: ``[n_pad]`` float32, per row the largest angle in degrees between its clean normal
        and a facet-graph neighbour's (0 on padding), for ``TrainConfig.sharp_fraction``.
    """

    features: np.ndarray
    targets: np.ndarray
    valid: np.ndarray
    hierarchy: graph.Hierarchy
    name: str
    level: str
    source: str
    n_faces: int
    unregistered: "Unregistered | None" = None
    crease: np.ndarray | None = None

    @property
    def signature(self) -> tuple:
        """The padded shapes, which decide which compiled program the example runs."""
        shapes = tuple(tuple(a.shape) for a in jax.tree_util.tree_leaves(self.hierarchy))
        if self.unregistered is not None:
            shapes += (self.unregistered.vertices.shape, self.unregistered.target_points.shape)
        return shapes


class Unregistered(NamedTuple):
    """What the Chamfer losses need of an example, in its normalised (unrotated) frame.

    Attributes:
      vertices: ``[V_pad, 3]`` float32 noisy vertices of the (sub)mesh
        (:func:`jaxdenoise.vertex_update.pad_mesh`).
      faces: ``[F_pad, 3]`` int32 in network row order (row k is the face of row k of
        ``features``), padding faces on the padding vertex; ``F_pad`` is the features' rows.
      face_mask: ``[F_pad]`` bool, True on real faces.
      target_points: ``[n_points, 3]`` float32 drawn uniformly on the clean surface of the same
        (sub)mesh: no vertex of the input is among them.
      target_mask: ``[n_points]`` bool, True on real points.
    """

    vertices: np.ndarray
    faces: np.ndarray
    face_mask: np.ndarray
    target_points: np.ndarray
    target_mask: np.ndarray


def unregistered_arrays(
    vertices: np.ndarray, faces: np.ndarray, clean_points: np.ndarray, n_face_pad: int,
    n_points_pad: int | None = None,
) -> Unregistered:
    """:class:`Unregistered` from a noisy (sub)mesh with faces in network order and clean points
    (padded to ``n_points_pad`` rows, masked, where given)."""
    padded_vertices, padded_faces, face_mask = vertex_update.pad_mesh(vertices, faces, n_face_pad=n_face_pad)
    n = clean_points.shape[0]
    n_pad = n if n_points_pad is None else n_points_pad
    return Unregistered(
        vertices=padded_vertices.astype(np.float32),
        faces=padded_faces,
        face_mask=face_mask,
        target_points=graph.pad_rows(clean_points.astype(np.float32), n_pad),
        target_mask=np.arange(n_pad) < n,
    )


def make_example(
    noisy_vertices: np.ndarray,
    clean_vertices: np.ndarray,
    faces: np.ndarray,
    face_ids: np.ndarray | None = None,
    graph_kind: str = "extended",
    seed: int = 0,
    name: str = "",
    level: str = "",
    source: str = "fresh",
    chamfer_points: int = 0,
    chamfer_target: str = "surface",
    prefilter: str = "none",
) -> Example:
    """An :class:`Example` from noisy and clean positions sharing ``faces``.

    The whole noisy mesh is normalised first (as at inference, where patches keep the whole
    mesh's frame), then cut to ``face_ids`` if given. ``seed`` seeds the Graclus visiting order
    and, with ``chamfer_points > 0``, the points drawn on the clean surface of the same faces
    (in the noisy mesh's normalised frame) for :attr:`Example.unregistered`; with
    ``chamfer_target="vertices"`` the targets are instead the clean vertices of the same faces
    (eq. 7-8's V), padded to a ladder bucket. ``prefilter``: the network's
    (:attr:`jaxdenoise.unet.UNetConfig.prefilter`), computed on the (sub)mesh as at inference.
    """
    clean_vertices = np.asarray(clean_vertices, dtype=np.float64)
    prepared = mesh.prepare(trimesh.Trimesh(vertices=noisy_vertices, faces=faces, process=False))
    clean_normals = mesh.face_normals_and_areas(clean_vertices, faces)[0]
    vertices, sub_faces = prepared.vertices, prepared.faces
    clean_faces = np.asarray(faces)
    if face_ids is not None:
        vertices, sub_faces, _ = patches.submesh(prepared.vertices, prepared.faces, face_ids)
        clean_normals = clean_normals[face_ids]
        clean_faces = clean_faces[face_ids]
    # The same preprocessing as inference (Morton order, hierarchy, features, padding).
    inputs = network_inputs(vertices, sub_faces, DenoiseOptions(graph_kind=graph_kind, seed=seed), prefilter)
    clean_normals = clean_normals[inputs.order]
    valid = np.flatnonzero(np.linalg.norm(clean_normals, axis=1) > 0).astype(np.int32)
    extra = None
    if chamfer_points > 0:
        if chamfer_target == "vertices":
            points = clean_vertices[np.unique(clean_faces)]
        else:
            points = metrics.sample_surface((clean_vertices, clean_faces), chamfer_points, seed=seed)
        points = (points - prepared.centre) / prepared.scale
        extra = unregistered_arrays(vertices, sub_faces[inputs.order], points, inputs.features.shape[0],
                                    n_points_pad=graph.bucket_size(len(points)) if chamfer_target == "vertices" else None)
    targets = graph.pad_rows(clean_normals.astype(np.float32), inputs.features.shape[0])
    return Example(
        features=inputs.features,
        targets=targets,
        valid=valid,
        hierarchy=graph.to_device(inputs.hierarchy),
        name=name,
        level=level,
        source=source,
        n_faces=int(sub_faces.shape[0]),
        unregistered=extra,
        crease=crease_angles(targets, inputs.hierarchy.graphs[0]),
    )


def crease_angles(normals: np.ndarray, g: graph.PaddedGraph) -> np.ndarray:
    """``[n_pad]`` float32 :func:`jaxdenoise.metrics.crease_angles` of padded ``normals`` over
    the padded graph ``g``; padding rows (zero normals) get 0."""
    return metrics.crease_angles(normals, np.asarray(g.senders), np.asarray(g.receivers)).astype(np.float32)


class ExampleSource:
    """Builds example ``k`` of a run deterministically from ``(config.steps_seed, k)``.

    Meshes are drawn in proportion to ``max(1, n_faces / patch_faces)`` (a large mesh gives as
    many patches as it holds, paper 6.2), the level uniformly from ``config.levels``, then a real
    noisy file (where one exists, with probability ``real_noisy_fraction``) or fresh noise, then a
    breadth-first patch from a random seed face where the mesh is above ``patch_faces``.
    """

    def __init__(self, meshes: Sequence[TrainingMesh], config: TrainConfig):
        if not meshes:
            raise ValueError("training needs at least one mesh")
        self.meshes = list(meshes)
        self.config = config
        weights = np.array([max(1.0, m.n_faces / config.patch_faces) for m in self.meshes])
        self.probabilities = weights / weights.sum()
        self._graphs: dict[int, tuple] = {}  # facet graph and adjacency of each large mesh

    def _adjacency(self, index: int):
        if index not in self._graphs:
            g = facet_graph(self.meshes[index].faces, self.config.graph_kind)
            self._graphs[index] = (g, patches.adjacency(g))
        return self._graphs[index]

    def build(self, k: int) -> Example:
        config = self.config
        rng = np.random.default_rng([config.steps_seed, 7, k])
        index = int(rng.choice(len(self.meshes), p=self.probabilities))
        m = self.meshes[index]
        level = config.levels[int(rng.integers(len(config.levels)))]
        # Real noisy files follow CNR's model: a run on another noise kind draws fresh noise only.
        if config.noise_kind == "normal" and level in m.noisy and rng.random() < config.real_noisy_fraction:
            noisy, source = m.noisy[level], "real"
        else:
            offset = noise.displacements(m.vertices, m.faces, noise.level_strength(level), config.noise_kind, rng)
            noisy, source = m.vertices + offset, "fresh"
        face_ids = None
        if m.n_faces > config.patch_faces:
            g, matrix = self._adjacency(index)
            face_ids = patches.training_patch(g, config.patch_faces, rng, matrix)
        return make_example(noisy, m.vertices, m.faces, face_ids, config.graph_kind, int(rng.integers(2**31)),
                            m.name, level, source, _chamfer_points(config), config.chamfer_target,
                            config.network.prefilter)


def validation_examples(meshes: Sequence[TrainingMesh], config: TrainConfig) -> list[Example]:
    """Fixed examples of held-back meshes: one fresh noise draw per mesh and level, no rotation,
    cut to one fixed patch above ``validation_patch_faces``."""
    out = []
    for i, m in enumerate(meshes):
        for j, level in enumerate(config.levels):
            rng = np.random.default_rng([config.seed, 11, i, j])
            offset = noise.displacements(m.vertices, m.faces, noise.level_strength(level), config.noise_kind, rng)
            face_ids = None
            if m.n_faces > config.validation_patch_faces:
                g = facet_graph(m.faces, config.graph_kind)
                face_ids = patches.training_patch(g, config.validation_patch_faces, rng)
            out.append(make_example(m.vertices + offset, m.vertices, m.faces, face_ids, config.graph_kind, 0,
                                    m.name, level, "fresh", _chamfer_points(config), config.chamfer_target,
                                    config.network.prefilter))
    return out


def _chamfer_points(config: TrainConfig) -> int:
    return config.chamfer_points if config.unregistered else 0


# --------------------------------------------------------------------------- loss and step


def angle_degrees(a: jnp.ndarray, b: jnp.ndarray) -> jnp.ndarray:
    """``[n]`` angle in degrees between rows of ``[n, 3]`` arrays, with a finite gradient everywhere.

    ``atan2(|a x b|, a . b)`` is accurate near 0 and 180 degrees, where ``acos`` of a rounded
    cosine is not and its gradient blows up; the tiny floor under the norm (an angle of 1e-6
    radians) keeps the gradient finite at identical normals.
    """
    cross = jnp.cross(a, b)
    sine = jnp.sqrt(jnp.sum(cross * cross, axis=-1) + 1e-12)
    cosine = jnp.sum(a * b, axis=-1)
    return jnp.degrees(jnp.arctan2(sine, cosine))


def rotate_features(features: jnp.ndarray, rotation: jnp.ndarray, extra_vectors: int = 0) -> jnp.ndarray:
    """Rotates the normal (columns 0-2), barycentre (3-5) and ``extra_vectors`` more vectors (a
    prefiltered normal, :attr:`jaxdenoise.unet.UNetConfig.extra_vectors`) of ``[n, >=6]``
    features by ``[3, 3]``."""
    return frames.to_frame(features, rotation, extra_vectors)


def loss_fn(params, features, hierarchy, rotation, rows, targets, weights, network: unet.UNetConfig,
            sign_flips: bool = False):
    """Weighted mean angle (degrees) on the sampled ``rows [k]`` between the network's normals
    for the rotated input and the rotated ``targets [k, 3]``; ``weights [k]`` are 0 on filler rows.
    With ``sign_flips``, the network works in a sign choice of its axes drawn from ``rotation``
    (:attr:`TrainConfig.frame_sign_flips`)."""
    flip = frames.sign_flip_of(rotation) if sign_flips else None
    predicted = unet.apply(params, rotate_features(features, rotation, network.extra_vectors), hierarchy, network,
                           rows=rows, frame_rotation=flip)
    angles = angle_degrees(predicted, targets @ rotation.T)
    return jnp.sum(weights * angles) / jnp.maximum(jnp.sum(weights), 1.0)


def chamfer_loss_fn(params, features, hierarchy, rotation, data: Unregistered, seed, network: unet.UNetConfig,
                    loss: str, samples: int, iterations: int, multiscale_iterations: tuple[int, ...],
                    solver: str = "scan", strength: float = implicit_update.DEFAULT_STRENGTH):
    """The Chamfer distance (eq. 7-8, units of the bounding-box diagonal) between the mesh that the
    vertex update builds from the network's normals and the clean points, all rotated by ``rotation``.

    ``data`` holds JAX arrays of :class:`Unregistered`; ``seed`` (a uint32 scalar) draws
    ``samples`` queries per side, None uses every vertex and point (validation). ``loss`` is
    ``"chamfer"`` (eq. 6, ``iterations`` steps, the finest head) or ``"chamfer_multiscale"``
    (eq. 9-10, ``multiscale_iterations`` coarsest first, every head).
    """
    predicted = unet.apply(params, rotate_features(features, rotation, network.extra_vectors), hierarchy, network)
    vertices = data.vertices @ rotation.T
    points = data.target_points @ rotation.T
    key = None if seed is None else jax.random.key(seed)
    common = dict(key=key, n_samples=samples)
    if loss == "chamfer_multiscale":
        return chamfer.multiscale_unregistered_loss(
            predicted, hierarchy.clusters, vertices, data.faces, data.face_mask, points, data.target_mask,
            iterations=multiscale_iterations, **common)
    normals = predicted[0] if network.multi_scale else predicted
    return chamfer.unregistered_loss(normals, vertices, data.faces, data.face_mask, points, data.target_mask,
                                     iterations=iterations, solver=solver, strength=strength, **common)


def _chamfer_options(config: TrainConfig) -> dict:
    """The static arguments of :func:`chamfer_loss_fn` that ``config`` decides."""
    return dict(network=config.network, loss=config.loss, samples=config.chamfer_samples,
                iterations=config.vertex_iterations, multiscale_iterations=tuple(config.multiscale_iterations),
                solver=config.vertex_solver, strength=config.implicit_strength)


def make_optimizer(config: TrainConfig) -> optax.GradientTransformation:
    """Adam at ``config.learning_rate``, constant or decayed (``config.schedule``); the step count
    of the schedule lives in the optimiser state, so a resumed run continues it exactly."""
    return _optimizer_of_key(_schedule_key(config))


def train_step_for(config: TrainConfig) -> Callable:
    """The jitted step of ``config``'s optimiser, network and loss, shared by every run with the
    same ones, so that runs in one process (a resumed run, the tests) reuse its compiled programs.
    Its arguments after ``(params, opt_state)`` are those of :func:`step_arguments`."""
    if config.unregistered:
        return _cached_chamfer_step(_schedule_key(config), **_chamfer_options(config))
    return _cached_step(_schedule_key(config), config.network, config.frame_sign_flips)


def _schedule_key(config: TrainConfig) -> tuple:
    updates = max(1, config.steps // config.accumulate)
    return (config.learning_rate, config.schedule, updates if config.schedule != "constant" else None,
            config.final_learning_rate_fraction, config.accumulate)


def _optimizer_of_key(key: tuple) -> optax.GradientTransformation:
    learning_rate, schedule, updates, fraction, accumulate = key
    if schedule == "constant":
        adam = optax.adam(learning_rate)
    else:
        adam = optax.adam(optax.cosine_decay_schedule(learning_rate, updates, alpha=fraction))
    # MultiSteps averages the gradients of `accumulate` calls and applies one update on the last.
    return adam if accumulate == 1 else optax.MultiSteps(adam, every_k_schedule=accumulate)


@functools.lru_cache(maxsize=8)
def _cached_chamfer_step(schedule: tuple, **options) -> Callable:
    return make_chamfer_train_step(_optimizer_of_key(schedule), **options)


@functools.lru_cache(maxsize=8)
def _cached_step(schedule: tuple, network: unet.UNetConfig, sign_flips: bool = False) -> Callable:
    return make_train_step(_optimizer_of_key(schedule), network, sign_flips)


def make_train_step(optimizer: optax.GradientTransformation, network: unet.UNetConfig,
                    sign_flips: bool = False) -> Callable:
    """A jitted ``(params, opt_state, features, hierarchy, rotation, rows, targets, weights) ->
    (params, opt_state, loss)``. It compiles once per padded signature (see :attr:`Example.signature`).
    ``sign_flips``: :attr:`TrainConfig.frame_sign_flips`."""
    if network.multi_scale:
        raise NotImplementedError("training the multi-scale heads is not implemented yet")

    @jax.jit
    def step(params, opt_state, features, hierarchy, rotation, rows, targets, weights):
        loss, grads = jax.value_and_grad(loss_fn)(params, features, hierarchy, rotation, rows, targets, weights, network,
                                                  sign_flips)
        updates, opt_state = optimizer.update(grads, opt_state, params)
        return optax.apply_updates(params, updates), opt_state, loss

    return step


def make_chamfer_train_step(optimizer: optax.GradientTransformation, **options) -> Callable:
    """A jitted ``(params, opt_state, features, hierarchy, rotation, data, seed) -> (params,
    opt_state, loss)`` on :func:`chamfer_loss_fn` with ``options`` (its static arguments). It
    compiles once per padded signature (see :attr:`Example.signature`)."""

    @jax.jit
    def step(params, opt_state, features, hierarchy, rotation, data, seed):
        loss, grads = jax.value_and_grad(chamfer_loss_fn)(params, features, hierarchy, rotation, data, seed, **options)
        updates, opt_state = optimizer.update(grads, opt_state, params)
        return optax.apply_updates(params, updates), opt_state, loss

    return step


def step_arguments(example: Example, config: TrainConfig, rng: np.random.Generator) -> tuple:
    """The arguments of a step after ``(params, opt_state)``, drawing from ``rng`` a rotation,
    then the sampled rows (angle loss) or the seed of the Chamfer queries."""
    features, rotation = jnp.asarray(example.features), jnp.asarray(random_rotation(rng).astype(np.float32))
    if not config.unregistered:
        rows, weights = sample_loss_rows(example, config, rng)
        return (features, example.hierarchy, rotation, jnp.asarray(rows), jnp.asarray(example.targets[rows]),
                jnp.asarray(weights))
    seed = jnp.asarray(rng.integers(2**32, dtype=np.uint32))
    return features, example.hierarchy, rotation, _device(example.unregistered), seed


def _device(data: Unregistered) -> Unregistered:
    return Unregistered(*(jnp.asarray(a) for a in data))


@partial(jax.jit, static_argnames=("network", "loss", "samples", "iterations", "multiscale_iterations", "solver",
                                   "strength"))
def _chamfer_eval(params, features, hierarchy, data, **options):
    return chamfer_loss_fn(params, features, hierarchy, jnp.eye(3, dtype=features.dtype), data, None, **options)


def example_chamfer(params, example: Example, config: TrainConfig) -> float:
    """The Chamfer loss of an unrotated example with every vertex and point (no sampling)."""
    return float(_chamfer_eval(params, jnp.asarray(example.features), example.hierarchy,
                               _device(example.unregistered), **_chamfer_options(config)))


# Chamfer losses are shown in thousandths of the bounding-box diagonal, angles in degrees.
def loss_unit(config: TrainConfig) -> tuple[str, float]:
    """``(unit, factor)``: how progress lines show ``config``'s loss."""
    return ("e-3 diag", 1e3) if config.unregistered else ("deg", 1.0)


@partial(jax.jit, static_argnames="network")
def _predict(params, features, hierarchy, network):
    return unet.apply(params, features, hierarchy, network)


def example_error(params, example: Example, network: unet.UNetConfig) -> float:
    """Mean angle in degrees over every valid face of an unrotated example."""
    out = _predict(params, jnp.asarray(example.features), example.hierarchy, network)
    rows = example.valid
    angles = angle_degrees(out[rows], jnp.asarray(example.targets[rows]))
    return float(jnp.mean(angles))


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """A ``[3, 3]`` rotation drawn uniformly (a normalised Gaussian quaternion)."""
    w, x, y, z = (q := rng.normal(size=4)) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def sample_rows(valid: np.ndarray, k: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``(rows [k] int32, weights [k] float32)``: ``k`` distinct valid rows, or all of them padded
    with weight-0 copies of the first when there are fewer."""
    if valid.size >= k:
        return np.sort(rng.choice(valid, size=k, replace=False)).astype(np.int32), np.ones(k, np.float32)
    rows = np.full(k, valid[0] if valid.size else 0, dtype=np.int32)
    rows[: valid.size] = valid
    weights = np.zeros(k, np.float32)
    weights[: valid.size] = 1.0
    return rows, weights


def sample_loss_rows(example: Example, config: TrainConfig, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """The ``config.sampled_faces`` rows of a step's loss: uniform over the valid rows, or with
    ``config.sharp_fraction`` of them drawn among the sharp ones (again if there are too few)."""
    k = config.sampled_faces
    sharp = example.valid[example.crease[example.valid] > config.sharp_angle] if config.sharp_fraction > 0 else ()
    k_sharp = int(round(config.sharp_fraction * k)) if len(sharp) else 0
    if k_sharp == 0:
        return sample_rows(example.valid, k, rng)
    rows_sharp = rng.choice(sharp, size=k_sharp, replace=len(sharp) < k_sharp).astype(np.int32)
    rows, weights = sample_rows(example.valid, k - k_sharp, rng)
    return np.concatenate([rows_sharp, rows]), np.concatenate([np.ones(k_sharp, np.float32), weights])


# --------------------------------------------------------------------------- state and checkpoints


@dataclass
class TrainState:
    """What a checkpoint holds: ``step`` steps are done; ``rng`` draws the next step's randomness."""

    params: dict
    opt_state: optax.OptState
    step: int
    rng: np.random.Generator
    history: list = field(default_factory=list)  # {"step", "loss", "validation"?, "seconds"} rows


def init_state(config: TrainConfig, optimizer: optax.GradientTransformation | None = None) -> TrainState:
    optimizer = make_optimizer(config) if optimizer is None else optimizer
    params = unet.init_params(jax.random.key(config.seed), config.network)
    return TrainState(params, optimizer.init(params), 0, np.random.default_rng([config.steps_seed, 5]))


def params_to_bytes(params: dict) -> bytes:
    """Flax msgpack serialisation of a parameter pytree (no pickle)."""
    return serialization.to_bytes(jax.device_get(params))


def params_from_bytes(data: bytes) -> dict:
    """The nested dict of JAX arrays that :func:`params_to_bytes` wrote."""
    return jax.tree_util.tree_map(jnp.asarray, serialization.msgpack_restore(data))


def save_params(path: str | os.PathLike, params: dict) -> Path:
    return _write_atomic(Path(path), params_to_bytes(params))


def load_params(path: str | os.PathLike) -> dict:
    return params_from_bytes(Path(path).read_bytes())


def _write_atomic(path: Path, data: bytes) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)  # a run killed mid-write leaves the previous checkpoint intact
    return path


def save_checkpoint(path: str | os.PathLike, state: TrainState, config: TrainConfig) -> Path:
    """Writes params, optimiser state, step, generator state, history and config as msgpack."""
    payload = {
        "params": serialization.to_state_dict(jax.device_get(state.params)),
        "opt_state": serialization.to_state_dict(jax.device_get(state.opt_state)),
        "step": state.step,
        # The generator state holds 128-bit integers, which msgpack cannot: JSON text keeps them.
        "rng": json.dumps(state.rng.bit_generator.state),
        "history": json.dumps(state.history),
        "config": json.dumps(config_to_dict(config)),
    }
    return _write_atomic(Path(path), serialization.msgpack_serialize(payload))


def load_checkpoint(path: str | os.PathLike, template: TrainState) -> tuple[TrainState, dict]:
    """``(state, config dict)`` from :func:`save_checkpoint`; ``template`` (:func:`init_state` of
    the same config) gives the optimiser state's structure."""
    payload = serialization.msgpack_restore(Path(path).read_bytes())
    params = jax.tree_util.tree_map(jnp.asarray, serialization.from_state_dict(template.params, payload["params"]))
    opt_state = serialization.from_state_dict(template.opt_state, payload["opt_state"])
    opt_state = jax.tree_util.tree_map(jnp.asarray, opt_state)
    rng = np.random.Generator(np.random.PCG64())
    rng.bit_generator.state = json.loads(payload["rng"])
    state = TrainState(params, opt_state, int(payload["step"]), rng, json.loads(payload["history"]))
    return state, json.loads(payload["config"])


class SavedRun(NamedTuple):
    """What a checkpoint says of its run, without the optimiser state (:func:`saved_run`)."""

    params: dict
    network: unet.UNetConfig
    step: int
    config: dict
    history: list


def saved_run(payload: dict) -> SavedRun:
    """The parameters, network configuration, step, run configuration and history of a restored
    checkpoint payload (``flax.serialization.msgpack_restore`` of a :func:`save_checkpoint` file)."""
    config = json.loads(payload["config"])
    network = dict(config["network"])
    network["widths"] = tuple(network["widths"])
    return SavedRun(payload["params"], unet.UNetConfig(**network), int(payload["step"]), config,
                    json.loads(payload["history"]))


def _with_defaults(saved: dict, defaults: dict) -> dict:
    """``saved`` with every key it lacks, at any depth, taken from ``defaults``."""
    out = dict(defaults)
    for key, value in saved.items():
        out[key] = _with_defaults(value, defaults[key]) if isinstance(value, dict) and isinstance(
            defaults.get(key), dict) else value
    return out


def initial_params(path: str | os.PathLike, template: dict) -> dict:
    """The parameters of a checkpoint or model file, checked against ``template``'s shapes.

    Layers of ``template`` that the file lacks (the extra heads of a multi-scale network started
    from a single-scale one) keep their fresh values from ``template``. A head's hidden layer that
    now has more inputs (``UNetConfig.head_sees_normal`` on a network trained without it), and a
    blend layer with more bases (``UNetConfig.blend_bilateral``), get zero weights for the new ones,
    so training starts from exactly the saved network's output.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"init_from: no file at {path}")
    payload = serialization.msgpack_restore(path.read_bytes())
    if not isinstance(payload, dict) or "params" not in payload:
        raise ValueError(f"init_from: {path} is neither a checkpoint nor a model file")

    def merge(fresh, saved, where):
        if not isinstance(fresh, dict):
            if _widened_head_input(where, np.shape(saved), np.shape(fresh)):
                extra = np.zeros((fresh.shape[0] - saved.shape[0], fresh.shape[1]), np.float32)
                return jnp.asarray(np.concatenate([np.asarray(saved), extra]))
            if _widened_blend(where, np.shape(saved), np.shape(fresh)):
                extra = np.zeros(np.shape(fresh)[:-1] + (fresh.shape[-1] - saved.shape[-1],), np.float32)
                return jnp.asarray(np.concatenate([np.asarray(saved), extra], axis=-1))
            if np.shape(saved) != np.shape(fresh):
                raise ValueError(f"init_from: {path} has {where} of shape {np.shape(saved)}, "
                                 f"the network needs {np.shape(fresh)}")
            return jnp.asarray(saved)
        return {k: merge(v, saved[k], f"{where}/{k}") if k in saved else v for k, v in fresh.items()}

    return merge(template, payload["params"], "params")


def _widened_blend(where: str, saved: tuple, fresh: tuple) -> bool:
    """Whether the head's blend layer gained bases (``UNetConfig.blend_bilateral`` appends them)."""
    return ("/blend/" in where and len(saved) == len(fresh) and saved[:-1] == fresh[:-1]
            and saved[-1] < fresh[-1])


def _widened_head_input(where: str, saved: tuple, fresh: tuple) -> bool:
    """Whether a head's hidden weights gained input rows (appended inputs), all else equal."""
    return (where.endswith("/hidden/w") and "/head" in where and len(saved) == len(fresh) == 2
            and saved[1] == fresh[1] and saved[0] < fresh[0])


# --------------------------------------------------------------------------- the loop


class ExamplePool:
    """``pool_size`` examples; at step s with ``s % refresh_every == 0`` (s > 0) the slot
    ``k % pool_size`` receives example ``k = pool_size - 1 + s // refresh_every``. The contents at
    any step follow from the step alone, which is what makes a resumed run exact."""

    def __init__(self, source: ExampleSource, config: TrainConfig, step: int = 0):
        self.source, self.config = source, config
        self.slots: list[Example | None] = [None] * config.pool_size
        newest = config.pool_size - 1 + step // config.refresh_every
        for k in range(max(0, newest - config.pool_size + 1), newest + 1):
            self.slots[k % config.pool_size] = source.build(k)
        self.build_seconds = 0.0

    def advance(self, step: int) -> None:
        """Called before step ``step`` runs."""
        if step > 0 and step % self.config.refresh_every == 0:
            k = self.config.pool_size - 1 + step // self.config.refresh_every
            start = time.perf_counter()
            self.slots[k % self.config.pool_size] = self.source.build(k)
            self.build_seconds += time.perf_counter() - start


class Progress:
    """A one-line progress bar on a terminal; a line every ``log_every`` steps otherwise."""

    def __init__(self, total: int, start: int, log_every: int, stream=None, unit: str = "deg", factor: float = 1.0):
        self.total, self.start, self.log_every = total, start, log_every
        self.unit, self.factor = unit, factor
        self.stream = sys.stdout if stream is None else stream
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.t0 = time.perf_counter()

    def update(self, step: int, loss: float, validation: float | None = None) -> None:
        done = step - self.start
        elapsed = time.perf_counter() - self.t0
        rate = done / elapsed if elapsed > 0 else 0.0
        eta = (self.total - step) / rate if rate > 0 else float("nan")
        width = 24
        filled = int(width * step / max(self.total, 1))
        text = (
            f"[{'#' * filled}{'.' * (width - filled)}] step {step}/{self.total}"
            + f" loss {loss * self.factor:6.2f} {self.unit}"
            + (f" val {validation * self.factor:6.2f} {self.unit}" if validation is not None else "")
            + f" {rate:5.2f} step/s elapsed {_clock(elapsed)} left {_clock(eta)}"
        )
        if self.tty:
            self.stream.write("\r" + text + ("\n" if step >= self.total else ""))
            self.stream.flush()
        elif step % self.log_every == 0 or step >= self.total or validation is not None:
            print(text, file=self.stream, flush=True)


def _clock(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "--:--"
    seconds = int(seconds)
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}" if seconds >= 3600 else f"{seconds // 60:02d}:{seconds % 60:02d}"


@dataclass
class TrainResult:
    params: dict
    state: TrainState
    history: list
    compiled_signatures: int
    seconds: float


def train(
    config: TrainConfig,
    meshes: Sequence[TrainingMesh],
    validation: Sequence[TrainingMesh] = (),
    workdir: str | os.PathLike | None = None,
    resume: bool = True,
    stream=None,
) -> TrainResult:
    """Trains for ``config.steps`` steps (counting steps a resumed checkpoint already did).

    Args:
      config: the run.
      meshes: training meshes; ``validation``: held-back meshes, scored every
        ``config.validation_every`` steps and at the end (mean angle over all faces, degrees).
      workdir: where ``checkpoint.msgpack`` is written every ``checkpoint_every_s`` seconds and
        at the end; with ``resume``, a checkpoint there is continued exactly.
      stream: where progress goes (stdout by default).
    """
    stream = sys.stdout if stream is None else stream
    optimizer = make_optimizer(config)
    state = init_state(config, optimizer)
    checkpoint = Path(workdir) / "checkpoint.msgpack" if workdir is not None else None
    if checkpoint is not None and resume and checkpoint.is_file():
        state, saved = load_checkpoint(checkpoint, state)
        mine = config_to_dict(config)
        # A key that an older checkpoint lacks (at any depth) had its default value then.
        saved = _with_defaults(saved, config_to_dict(TrainConfig()))
        # init_from only decides where a new run starts, so a resumed run may name another copy.
        differ = sorted(k for k in mine if k not in ("steps", "checkpoint_every_s", "log_every", "validation_every",
                                                     "init_from")
                        and saved[k] != mine[k])
        if differ:
            raise ValueError(f"{checkpoint} was written by a different configuration ({', '.join(differ)} differ)")
        print(f"resuming {checkpoint} at step {state.step}", file=stream, flush=True)
    elif config.init_from:
        state.params = initial_params(config.init_from, state.params)
        print(f"starting from the parameters of {config.init_from}", file=stream, flush=True)
    start_time = time.perf_counter()
    source = ExampleSource(meshes, config)
    pool = ExamplePool(source, config, state.step)
    held_back = validation_examples(validation, config) if validation else []
    step_fn = train_step_for(config)
    signatures = set()
    progress = Progress(config.steps, state.step, config.log_every, stream, *loss_unit(config))
    last_save = time.perf_counter()
    recent: list[float] = []

    def validate() -> float | None:
        if not held_back:
            return None
        if config.unregistered:
            return float(np.mean([example_chamfer(state.params, e, config) for e in held_back]))
        return float(np.mean([example_error(state.params, e, config.network) for e in held_back]))

    while state.step < config.steps:
        pool.advance(state.step)
        rng = state.rng
        example = pool.slots[int(rng.integers(config.pool_size))]
        signatures.add(example.signature)
        params, opt_state, loss = step_fn(state.params, state.opt_state, *step_arguments(example, config, rng))
        loss = float(loss)
        state.params, state.opt_state, state.step = params, opt_state, state.step + 1
        recent = (recent + [loss])[-config.log_every:]
        row = {"step": state.step, "loss": loss, "mesh": example.name, "level": example.level, "faces": example.n_faces}
        val = None
        if held_back and config.validation_every and state.step % config.validation_every == 0:
            val = row["validation"] = validate()
        state.history.append(row)
        progress.update(state.step, float(np.mean(recent)), val)
        if checkpoint is not None and time.perf_counter() - last_save >= config.checkpoint_every_s:
            save_checkpoint(checkpoint, state, config)
            last_save = time.perf_counter()
    if held_back and (not state.history or "validation" not in state.history[-1]):
        final = validate()
        if state.history:
            state.history[-1]["validation"] = final
        unit, factor = loss_unit(config)
        print(f"validation at step {state.step}: {final * factor:.2f} {unit}", file=stream, flush=True)
    if checkpoint is not None:
        save_checkpoint(checkpoint, state, config)
    return TrainResult(state.params, state, state.history, len(signatures), time.perf_counter() - start_time)
