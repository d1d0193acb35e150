"""Training examples (paper 6.2): clean meshes, noisy versions, patches, and the pool a run draws from.

    TrainingMesh (clean mesh + real noisy versions)
      -> ExampleSource.build(k): a deterministic draw of mesh, noise level, noise and patch, then
         prepare -> :func:`jaxdenoise.features.network_inputs` -> targets, padded (numpy)
      -> ExamplePool: ``pool_size`` examples, one slot rebuilt every ``refresh_every`` steps

Example k depends only on ``(seed, k)`` and the pool's contents only on the step count, which is
what makes a resumed run exact. The facet graph and the Graclus weights depend only on dot
products and distances, which a rotation keeps, so one hierarchy serves every rotation of its
example and a step only rotates the six input features and the targets.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple, Sequence

import jax
import numpy as np
import trimesh

from jaxdenoise import features, graph, mesh, metrics, noise, noise_level, patches, vertex_update
from jaxdenoise.facet_graph import facet_graph
from jaxdenoise.training import cascade
from jaxdenoise.training.config import TrainConfig


@dataclass
class TrainingMesh:
    """A clean mesh and the real noisy versions of it that exist.

    Attributes:
      name: the mesh's name.
      vertices: ``[n_vertex, 3]`` float64 clean positions (any frame).
      faces: ``[n_face, 3]`` int64.
      noisy: ``{level: [n_vertex, 3]}`` real noisy positions with the same faces (CNR files).
      category: ``"cad"``, ``"smooth"``, ``"detailed"`` or None.
      levels: the levels this mesh is drawn at (None: the run's ``TrainConfig.levels``). A level
        with no noise model of its own (``"scan"``, :func:`scan_training_meshes`) always uses
        its entry of ``noisy``.
    """

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    noisy: dict = field(default_factory=dict)
    category: str | None = None
    levels: tuple | None = None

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


SCAN_LEVEL = "scan"


def scan_training_meshes(meshes: Sequence[TrainingMesh], views: int, seed: int = 0, settings=None) -> list[TrainingMesh]:
    """Simulated depth-camera scans (:mod:`jaxdenoise.scans`) of each mesh from ``views``
    viewpoints, as training meshes drawn at their one level, ``"scan"``: the clean depth map's
    mesh, with the noisy depth map's on the same faces. Named ``NAME_scanV``; the category kept.

    The noise is drawn once per scan (a fixed pool, as the authors' real-data training had):
    its model lives along the camera's rays, which fresh noise of :mod:`jaxdenoise.noise` is not.
    """
    from jaxdenoise import scans

    settings = scans.ScanSettings() if settings is None else settings
    out = []
    by_name = {m.name: m for m in meshes}
    originals = [(m.name, trimesh.Trimesh(m.vertices, m.faces, process=False)) for m in meshes]
    for scan in scans.scan_pairs(originals, seed, views, settings):
        clean = np.asarray(scan.clean.vertices, dtype=np.float64)
        out.append(TrainingMesh(f"{scan.name}_scan{scan.view}", clean, np.asarray(scan.clean.faces, dtype=np.int64),
                                {SCAN_LEVEL: np.asarray(scan.noisy.vertices, dtype=np.float64)},
                                by_name[scan.name].category, (SCAN_LEVEL,)))
    return out


def _draw_level(m: TrainingMesh, config: TrainConfig, rng: np.random.Generator):
    """``(level, noisy positions, source)`` of one example of ``m``. Each optional draw happens
    only when its option is on, so a run without it draws what it always drew (and a resumed
    run stays exact)."""
    if m.levels is not None:  # a mesh with its own levels, such as a scan
        level = m.levels[int(rng.integers(len(m.levels)))]
        if isinstance(level, str) and level not in noise.LEVELS:  # no noise model: the stored noisy mesh
            if level not in m.noisy:
                raise ValueError(f"{m.name}: level {level!r} has no noise model and the mesh has no noisy version of it")
            return level, m.noisy[level], "real"
        strength = noise.level_strength(level)
    else:
        # One draw among levels and train_strengths: with no strengths, the draw the paper's runs made.
        pick = int(rng.integers(len(config.levels) + len(config.train_strengths)))
        if pick < len(config.levels):
            level = config.levels[pick]
            strength = noise.level_strength(level)
        else:
            strength = float(config.train_strengths[pick - len(config.levels)])
            level = f"{strength:g}"
    if config.clean_fraction > 0 and rng.random() < config.clean_fraction:
        return "clean", m.vertices, "clean"
    # Real noisy files follow CNR's model: a run on another noise kind draws fresh noise only.
    if config.noise_kind == "normal" and level in m.noisy and rng.random() < config.real_noisy_fraction:
        return level, m.noisy[level], "real"
    kind, source = config.noise_kind, "fresh"
    if config.impulsive_fraction > 0 and rng.random() < config.impulsive_fraction:
        kind, source = "impulsive", "impulsive"
    return level, m.vertices + noise.displacements(m.vertices, m.faces, strength, kind, rng), source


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
      features: ``[n_pad, 6]`` float32 unit noisy normal and barycentre (normalised frame); with
        the border channel ``[n_pad, 7]``, then 1 on faces on the whole mesh's boundary.
      targets: ``[n_pad, 3]`` float32 clean unit normals, zero on padding and degenerate faces.
      valid: ``[n_valid]`` int32 rows whose target is defined (what the loss samples from).
      hierarchy: the padded :class:`jaxdenoise.graph.Hierarchy`, as JAX arrays.
      name, level: where the example comes from (``level`` is a CNR level name, a strength of
        ``TrainConfig.train_strengths`` such as ``"0.6"``, or ``"clean"``).
      source: ``"real"`` (a noisy file), ``"fresh"`` (noise drawn for this example),
        ``"impulsive"`` (impulsive noise drawn for it) or ``"clean"`` (no noise).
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
    border_channel: bool = False,
    noise_channel: bool = False,
) -> Example:
    """An :class:`Example` from noisy and clean positions sharing ``faces``.

    The whole noisy mesh is normalised first (as at inference, where patches keep the whole
    mesh's frame), then cut to ``face_ids`` if given. ``seed`` seeds the Graclus visiting order
    and, with ``chamfer_points > 0``, the points drawn on the clean surface of the same faces
    (in the noisy mesh's normalised frame) for :attr:`Example.unregistered`; with
    ``chamfer_target="vertices"`` the targets are instead the clean vertices of the same faces
    (eq. 7-8's V), padded to a ladder bucket. ``border_channel`` adds the network's seventh input
    (:attr:`jaxdenoise.unet.UNetConfig.border_channel`), from the whole mesh's boundary as at
    inference, so a patch's cut edges are not marked. ``noise_channel`` adds the noise input
    (:attr:`jaxdenoise.unet.UNetConfig.noise_channel`), estimated on the example's own faces: at
    inference it is the whole mesh's, which a patch of thousands of faces under the same noise
    reads alike (the estimate is a median), at a fraction of the cost per example.
    """
    clean_vertices = np.asarray(clean_vertices, dtype=np.float64)
    prepared = mesh.prepare(trimesh.Trimesh(vertices=noisy_vertices, faces=faces, process=False))
    clean_normals = mesh.face_normals_and_areas(clean_vertices, faces)[0]
    vertices, sub_faces = prepared.vertices, prepared.faces
    clean_faces = np.asarray(faces)
    border = prepared.border if border_channel else None
    if face_ids is not None:
        vertices, sub_faces, _ = patches.submesh(prepared.vertices, prepared.faces, face_ids)
        clean_normals = clean_normals[face_ids]
        clean_faces = clean_faces[face_ids]
        border = None if border is None else border[face_ids]
    # The same preprocessing as inference (Morton order, hierarchy, features, padding).
    # The whole mesh says whether it is open: a patch's outline would pass for a scan's border.
    level_in = noise_level.noise_channel(vertices, sub_faces, open_mesh=bool(prepared.border.any())) \
        if noise_channel else None
    inputs = features.network_inputs(vertices, sub_faces, graph_kind, seed, border, level_in)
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
        self._graphs: dict[tuple, tuple] = {}  # facet graph and adjacency of each large mesh
        self._coarse: dict[int, TrainingMesh] = {}  # coarse versions, made on first use

    def _adjacency(self, index: int, m: TrainingMesh, coarse: bool):
        if (index, coarse) not in self._graphs:
            g = facet_graph(m.faces, self.config.graph_kind)
            self._graphs[index, coarse] = (g, patches.adjacency(g))
        return self._graphs[index, coarse]

    def coarse_mesh(self, index: int) -> TrainingMesh:
        """The coarse version of mesh ``index`` (:func:`jaxdenoise.training.coarse.coarse_version`)."""
        if index not in self._coarse:
            from jaxdenoise.training.coarse import coarse_version  # it imports this module

            self._coarse[index] = coarse_version(self.meshes[index], self.config.coarse_ratio)
        return self._coarse[index]

    def build(self, k: int) -> Example:
        config = self.config
        rng = np.random.default_rng([config.steps_seed, 7, k])
        index = int(rng.choice(len(self.meshes), p=self.probabilities))
        # Drawn only when the option is on, so a run without it draws what it always drew.
        coarse = config.coarse_fraction > 0 and rng.random() < config.coarse_fraction
        m = self.coarse_mesh(index) if coarse else self.meshes[index]
        level, noisy, source = _draw_level(m, config, rng)
        face_ids = None
        if m.n_faces > config.patch_faces:
            g, matrix = self._adjacency(index, m, coarse)
            face_ids = patches.training_patch(g, config.patch_faces, rng, matrix)
        noisy = _first_stage(noisy, m.faces, face_ids, config)
        return make_example(noisy, m.vertices, m.faces, face_ids, config.graph_kind, int(rng.integers(2**31)),
                            m.name, level, source, _chamfer_points(config), config.chamfer_target,
                            config.network.border_channel, config.network.noise_channel)


def validation_draws(meshes: Sequence[TrainingMesh], config: TrainConfig):
    """Yields ``(mesh, level, noisy positions, face_ids or None, source)`` for each held-back mesh
    and level: one fresh noise draw per mesh and level (a mesh with its own levels, such as a scan:
    its stored noisy version of each), cut to one fixed patch above ``validation_patch_faces``."""
    for i, m in enumerate(meshes):
        for j, level in enumerate(config.levels if m.levels is None else m.levels):
            rng = np.random.default_rng([config.seed, 11, i, j])
            if m.levels is not None and level in m.noisy:
                offset = m.noisy[level] - m.vertices
            else:
                offset = noise.displacements(m.vertices, m.faces, noise.level_strength(level), config.noise_kind, rng)
            face_ids = None
            if m.n_faces > config.validation_patch_faces:
                g = facet_graph(m.faces, config.graph_kind)
                face_ids = patches.training_patch(g, config.validation_patch_faces, rng)
            source = "real" if m.levels is not None and level in m.noisy else "fresh"
            yield m, level, m.vertices + offset, face_ids, source


def validation_examples(meshes: Sequence[TrainingMesh], config: TrainConfig,
                        stages_in_front: Sequence | None = None) -> list[Example]:
    """Fixed examples of held-back meshes (:func:`validation_draws`), not rotated; in a cascade,
    what its first stage makes of each. ``stages_in_front`` (``(params, network)`` pairs of
    :func:`jaxdenoise.training.cascade.load_stage`), where given, replaces ``cascade_from``: each
    draw goes through them in turn, for scoring a chain of stages (a model run again on its own
    output, say) without training one."""
    def seen(noisy, m, face_ids):
        if stages_in_front is None:
            return _first_stage(noisy, m.faces, face_ids, config)
        for stage in stages_in_front:
            noisy = cascade.first_stage(noisy, m.faces, face_ids, stage)
        return noisy

    return [make_example(seen(noisy, m, face_ids), m.vertices, m.faces, face_ids,
                         config.graph_kind, 0, m.name, level, source, _chamfer_points(config), config.chamfer_target,
                         config.network.border_channel, config.network.noise_channel)
            for m, level, noisy, face_ids, source in validation_draws(meshes, config)]


def _first_stage(noisy: np.ndarray, faces: np.ndarray, face_ids, config: TrainConfig) -> np.ndarray:
    """The input of an example: ``noisy`` itself, or in a cascade (``config.cascade_from``) what
    the first stage makes of the example's faces."""
    if config.cascade_from is None:
        return noisy
    return cascade.first_stage(noisy, faces, face_ids, cascade.load_stage(config.cascade_from))


def _chamfer_points(config: TrainConfig) -> int:
    """Points drawn on the clean surface per example: only the Chamfer losses need them."""
    return config.chamfer_points if config.unregistered else 0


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
