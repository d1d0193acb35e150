"""From a ``trimesh.Trimesh`` to a denoised one: the whole pipeline of the paper in one place.

    load -> prepare (merge, normalise) -> facet graph -> coarsening hierarchy -> pad
         -> jit U-Net (per patch on large meshes) -> vertex update -> bilateral refinement
         -> caller's frame -> mesh

Numpy does everything whose sizes depend on the data; JAX sees padded, bucketed shapes only.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import NamedTuple

import jax
import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from jaxdenoise import baselines, coarsening, facet_graph, frame, graph, mesh, patches, refinement, unet, vertex_update, weights


# The vertex-update iterations of denoise. The paper runs 60, "chosen empirically" for its
# network (section 6.3). With the bundled network's normals, each iteration past a few also moves
# the vertices towards the normals' errors: over the 24 training meshes at n1-n3, 15 iterations
# give the lowest mean angular error (5.30 degrees against 5.42 at 60) and a lower vertex distance
# (0.664 against 0.704 x 1e-3 of the diagonal) (benchmarks/results/inference_options_train.json,
# python -m benchmarks.bench_inference_options --averaging none,signs --split train). The tuned baselines
# choose their vertex iterations on the training meshes too (bench_baselines).
DENOISE_ITERATIONS = 15


@dataclass(frozen=True)
class DenoiseOptions:
    """How a mesh is denoised.

    Attributes:
      iterations: vertex-update iterations: :data:`DENOISE_ITERATIONS` (15), chosen on the
        training meshes for the bundled network; the paper's is 60 (section 6.3).
      multiscale_iterations: for a multi-scale network, the iterations of eq. 10 per level from
        the coarsest to the finest (paper 7.4: 80, 20, 20); ``iterations`` is then unused.
      patch_faces: meshes above this many faces are processed in overlapping breadth-first
        patches of at most this size (paper 6.2), which bounds memory whatever the mesh size.
      halo_rings: rings of facet-graph neighbours around each patch's core, so that every core
        face sees (nearly) the context it would see in the whole mesh.
      graph_kind: ``"extended"`` (faces sharing a vertex, paper 5.1) or ``"dual"``.
      seed: seeds the Graclus visiting order, the patch seeds and the averaging rotations;
        fixed for reproducibility.
      frame_averaging: test-time averaging of the network over orientations of its frame; the
        unit normals of every pass are averaged, and the result stays rotation-equivariant,
        since the orientations are taken relative to the network's frame. ``"none"`` (the
        default): one pass. ``"signs"``: the four right-handed sign choices of the principal
        axes (:data:`jaxdenoise.frame.AXIS_SIGNS`), four passes. Those axes are defined only up
        to their signs; the network's frame picks them by the sign of the third moments, which is arbitrary
        wherever a shape is nearly symmetric, and averaging over all four makes the result
        independent of that choice (frame averaging, Puny et al., ICLR 2022). ``"random"``: the
        frame and ``frame_rotations - 1`` random rotations of it. Measured with the bundled
        network at 15 iterations (``benchmarks/results/inference_options.json`` and
        ``inference_options_train.json``): on the three held-back training meshes signs lower
        the error from 7.24 to 7.08 degrees (8 of 9 cases), but on the 21 meshes it was trained
        on they raise it from 5.30 to 5.48 on average (not lower on 34 of 63 cases), by up to 3.7 on
        CAD parts (abc_00007974, fandisk), so they are not the default; 8 random orientations
        raise it everywhere (7.94 on the held-back meshes): the network relies on its principal
        axes, along which a CAD part's faces line up. Networks with per-face frames
        (``frame="local"``) have no frame to average over and run once.
      frame_rotations: how many orientations ``frame_averaging="random"`` averages over.
      refinement: what follows the vertex update (:mod:`jaxdenoise.refinement`; not in the
        paper): bilateral normal filtering on the updated mesh, then the vertex update again. It
        smooths the face-to-face roughness that the network's separately predicted normals
        leave, and keeps creases. ``"bilateral"``: one setting for every mesh
        (:data:`jaxdenoise.refinement.REFINEMENT`), chosen on the training meshes; over their 72
        cases (n1-n3) it lowers the bundled model's mean angular error from 5.31 to 5.07
        degrees. ``"adaptive"`` (the default): three passes with a narrower range weight on
        mostly flat meshes, one lighter pass on the others
        (:data:`jaxdenoise.refinement.ADAPTIVE`, chosen on the same cases): 4.94 there. Chosen
        without the mesh it is scored on (leave one mesh out), the adaptive rule gives 4.97
        and the single setting 5.11 (``benchmarks/results/refinement_train.json``). It runs after
        the multi-scale update too: on the unregistered runs' test cases either setting lowers
        every model's angular error, multi-scale ones included, the adaptive one most (the
        standard model's from 4.71 to 3.61 degrees), at nearly the same vertex distance
        (``unregistered_figure12_refined.json``, ``unregistered_figure12_adaptive.json``).
        ``"none"``: the paper's pipeline.
    """

    iterations: int = DENOISE_ITERATIONS
    multiscale_iterations: tuple[int, ...] = vertex_update.DEFAULT_MULTISCALE_ITERATIONS
    patch_faces: int = 120_000
    halo_rings: int = 8
    graph_kind: str = "extended"
    seed: int = 0
    frame_averaging: str = "none"
    frame_rotations: int = 8
    refinement: str = "adaptive"

    def __post_init__(self):
        if self.refinement not in refinement.REFINEMENTS:
            raise ValueError(f"refinement must be one of {refinement.REFINEMENTS}, got {self.refinement!r}")
        if self.frame_averaging not in FRAME_AVERAGING:
            raise ValueError(f"frame_averaging must be one of {FRAME_AVERAGING}, got {self.frame_averaging!r}")
        if isinstance(self.frame_rotations, bool) or not isinstance(self.frame_rotations, (int, np.integer)) \
                or self.frame_rotations < 1:
            raise ValueError(f"frame_rotations must be a whole number >= 1, got {self.frame_rotations!r}")


FRAME_AVERAGING = ("none", "signs", "random")


def averaging_rotations(mode: str, count: int = 8, seed: int = 0) -> np.ndarray:
    """``[k, 3, 3]`` float32 rotations of the network's frame for
    :attr:`DenoiseOptions.frame_averaging`: ``"none"``, the identity; ``"signs"``,
    :data:`jaxdenoise.frame.AXIS_SIGNS`; ``"random"``, the identity then ``count - 1`` rotations
    drawn uniformly from SO(3) with ``seed``."""
    if mode == "none":
        return np.eye(3, dtype=np.float32)[None]
    if mode == "signs":
        return frame.AXIS_SIGNS.copy()
    if mode != "random":
        raise ValueError(f"frame averaging must be one of {FRAME_AVERAGING}, got {mode!r}")
    rotations = [np.eye(3)]
    if count > 1:
        rotations += list(Rotation.random(count - 1, random_state=seed).as_matrix())
    return np.asarray(rotations, dtype=np.float32)


# The prefilter of UNetConfig(prefilter="bilateral"): bilateral normal filtering at the parameters
# that bench_baselines tuned for n2 on the training meshes (n1 and n3 tuned to nearly the same:
# benchmarks/results/baselines.md), so one setting serves every noise level. The deviations are
# the ones the blend's bilateral passes use (unet.BLEND_BILATERAL), kept in one place.
BILATERAL_PREFILTER = dict(**unet.BLEND_BILATERAL, normal_iterations=5)


def face_features(vertices: np.ndarray, faces: np.ndarray, g, prefilter: str = "none") -> np.ndarray:
    """Network inputs ``[n_face, 6]`` float32: unit normal then barycentre (paper 6.1); with
    ``prefilter="bilateral"``, ``[n_face, 9]``: then the bilateral-filtered normal
    (:data:`BILATERAL_PREFILTER`).

    ``vertices`` are normalised (centred, unit bounding-box diagonal); ``g`` is the facet graph,
    whose neighbours stand in for the normal of a zero-area face.
    """
    if prefilter not in unet.PREFILTERS:
        raise ValueError(f"prefilter must be one of {unet.PREFILTERS}, got {prefilter!r}")
    normals = mesh.filled_face_normals(vertices, faces, g.senders, g.receivers)
    columns = [normals, mesh.face_barycentres(vertices, faces)]
    if prefilter == "bilateral":
        filtered = baselines.bilateral_normals(vertices, faces, graph=g, **BILATERAL_PREFILTER)
        # A zero-area face keeps its zero normal through the filter: it takes its filled one.
        columns.append(np.where(np.linalg.norm(filtered, axis=1, keepdims=True) > 0.5, filtered, normals))
    return np.concatenate(columns, axis=1).astype(np.float32)


def enable_compilation_cache(path: str | os.PathLike | None = None) -> Path | None:
    """Keeps compiled programs on disk, so a new process skips most of the network's compile.

    Uses ``path``, else ``$JAXDENOISE_CACHE``, else ``~/.cache/jaxdenoise/xla``. Does nothing
    where the caller already configured a JAX cache directory or set ``JAXDENOISE_CACHE=off``.
    Returns the directory in use, or None.
    """
    current = jax.config.jax_compilation_cache_dir
    if current:
        return Path(current)
    chosen = path or os.environ.get("JAXDENOISE_CACHE") or Path.home() / ".cache" / "jaxdenoise" / "xla"
    if str(chosen).lower() == "off":
        return None
    chosen = Path(chosen)
    try:
        chosen.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None  # a read-only home: compile in memory as usual
    jax.config.update("jax_compilation_cache_dir", str(chosen))
    return chosen


@partial(jax.jit, static_argnames="config")
def _apply(params, features, hierarchy, config, frame_rotation=None):
    return unet.apply(params, features, hierarchy, config, frame_rotation=frame_rotation)


def _averaged_outputs(params, config, inputs: NetworkInputs, options: DenoiseOptions):
    """The network's output for one (sub)mesh, averaged over the orientations of its frame that
    ``options.frame_averaging`` names: ``[n_pad, 3]`` unit normals, or a tuple of them per level."""
    hierarchy = graph.to_device(inputs.hierarchy)
    rotations = averaging_rotations(options.frame_averaging, options.frame_rotations, options.seed)
    if len(rotations) == 1 or config.frame == "local":  # per-face frames: no frame to turn
        return _apply(params, inputs.features, hierarchy, config)
    total = None
    for rotation in rotations:
        out = _apply(params, inputs.features, hierarchy, config, rotation)
        out = out if isinstance(out, tuple) else (out,)
        total = list(out) if total is None else [t + o for t, o in zip(total, out)]
    # Padding rows stay zero; the sum of unit vectors that agree to within a few degrees is
    # never near zero elsewhere, but the floor keeps a degenerate row finite.
    averaged = [t / np.maximum(np.linalg.norm(t, axis=-1, keepdims=True), 1e-12) for t in map(np.asarray, total)]
    return tuple(averaged) if config.multi_scale else averaged[0]


class NetworkInputs(NamedTuple):
    """What the network needs for one (sub)mesh, padded, in numpy.

    Attributes:
      order: ``[n_face]`` the Morton permutation: row k of the padded arrays is face ``order[k]``.
      features: ``[n_face_pad, 6]`` float32 inputs (:func:`face_features`), zero on padding.
      hierarchy: the padded :class:`jaxdenoise.graph.Hierarchy` (numpy arrays).
    """

    order: np.ndarray
    features: np.ndarray
    hierarchy: graph.Hierarchy


def network_inputs(vertices: np.ndarray, faces: np.ndarray, options: DenoiseOptions | None = None,
                   prefilter: str = "none") -> NetworkInputs:
    """Preprocessing of one (sub)mesh: Morton order, Graclus hierarchy, features (with the
    network's ``prefilter``, :func:`face_features`), padding.

    The network is equivariant to face order, so faces are visited along a Morton curve, which
    keeps graph neighbours close in memory (several times faster gathers on large meshes).
    """
    options = DenoiseOptions() if options is None else options
    order = mesh.morton_order(mesh.face_barycentres(vertices, faces))
    faces = faces[order]
    h = coarsening.mesh_hierarchy(vertices, faces, kind=options.graph_kind, seed=options.seed, levels=3, steps_per_level=2)
    features = face_features(vertices, faces, h.graphs[0], prefilter)
    padded = graph.pad_hierarchy(h.graphs, h.clusters)
    return NetworkInputs(order, graph.pad_rows(features, padded.graphs[0].node_mask.shape[0]), padded)


def _predict_one(params, config, vertices, faces, options: DenoiseOptions) -> np.ndarray:
    """Network normals ``[n_face, 3]`` for one (sub)mesh that fits in memory, in caller order."""
    inputs = network_inputs(vertices, faces, options, config.prefilter)
    out = _averaged_outputs(params, config, inputs, options)
    normals = np.empty((len(faces), 3))
    normals[inputs.order] = np.asarray(out)[: len(faces)]
    return normals


def predict_normals(
    prepared: mesh.PreparedMesh, params, config: unet.UNetConfig | None = None, options: DenoiseOptions | None = None
) -> np.ndarray:
    """Denoised unit face normals ``[n_face, 3]`` of a prepared mesh, by patches where it is large."""
    config = unet.UNetConfig() if config is None else config
    options = DenoiseOptions() if options is None else options
    if prepared.n_faces <= options.patch_faces:
        return _predict_one(params, config, prepared.vertices, prepared.faces, options)
    g = facet_graph.facet_graph(prepared.faces, kind=options.graph_kind)
    normals = np.zeros((prepared.n_faces, 3))
    for patch in patches.make_patches(g, options.patch_faces, options.halo_rings, seed=options.seed):
        sub_vertices, sub_faces, _ = patches.submesh(prepared.vertices, prepared.faces, patch.face_ids)
        predicted = _predict_one(params, config, sub_vertices, sub_faces, options)
        normals[patch.face_ids[patch.core_mask]] = predicted[patch.core_mask]
    return normals


class MultiScaleNormals(NamedTuple):
    """What a multi-scale network gives the vertex update of eq. 9-10, for a whole mesh.

    Attributes:
      normals: ``[normals of the faces [n_face, 3], of the level-1 clusters [n_1, 3], of the
        level-2 clusters [n_2, 3]]``; faces in the caller's order.
      clusters: ``[level-1 cluster of each face [n_face], level-2 cluster of each level-1
        cluster [n_1]]``.
    """

    normals: list
    clusters: list


def _predict_one_multiscale(params, config, vertices, faces, options: DenoiseOptions) -> MultiScaleNormals:
    inputs = network_inputs(vertices, faces, options, config.prefilter)
    outputs = _averaged_outputs(params, config, inputs, options)
    counts = [int(np.asarray(g.node_mask).sum()) for g in inputs.hierarchy.graphs]
    levels = [np.asarray(o, dtype=np.float64)[:n] for o, n in zip(outputs, counts)]
    clusters = [np.asarray(c)[:n] for c, n in zip(inputs.hierarchy.clusters, counts)]
    # Rows of level 0 follow the Morton order of the faces: back to the caller's.
    face_normals, face_cluster = np.empty_like(levels[0]), np.empty_like(clusters[0])
    face_normals[inputs.order], face_cluster[inputs.order] = levels[0], clusters[0]
    return MultiScaleNormals([face_normals, levels[1], levels[2]], [face_cluster, clusters[1]])


def predict_multiscale(
    prepared: mesh.PreparedMesh, params, config: unet.UNetConfig, options: DenoiseOptions | None = None
) -> MultiScaleNormals:
    """The normals of every level of a multi-scale network, by patches where the mesh is large.

    With patches, each patch's clusters keep their own numbers, offset past those of the patches
    before; a cluster cut by the edge of a patch's core keeps only its core faces. The result is
    one partition of the whole mesh per level, which is all eq. 9-10 need.
    """
    if not config.multi_scale:
        raise ValueError("predict_multiscale needs a network with multi_scale=True")
    options = DenoiseOptions() if options is None else options
    if prepared.n_faces <= options.patch_faces:
        return _predict_one_multiscale(params, config, prepared.vertices, prepared.faces, options)
    g = facet_graph.facet_graph(prepared.faces, kind=options.graph_kind)
    face_normals = np.zeros((prepared.n_faces, 3))
    face_cluster = np.zeros(prepared.n_faces, dtype=np.int64)
    level1, level2, level1_cluster = [], [], []
    offset1 = offset2 = 0
    for patch in patches.make_patches(g, options.patch_faces, options.halo_rings, seed=options.seed):
        sub_vertices, sub_faces, _ = patches.submesh(prepared.vertices, prepared.faces, patch.face_ids)
        out = _predict_one_multiscale(params, config, sub_vertices, sub_faces, options)
        core = patch.core_mask
        face_normals[patch.face_ids[core]] = out.normals[0][core]
        face_cluster[patch.face_ids[core]] = out.clusters[0][core] + offset1
        level1.append(out.normals[1])
        level2.append(out.normals[2])
        level1_cluster.append(out.clusters[1] + offset2)
        offset1 += out.normals[1].shape[0]
        offset2 += out.normals[2].shape[0]
    return MultiScaleNormals([face_normals, np.concatenate(level1), np.concatenate(level2)],
                             [face_cluster, np.concatenate(level1_cluster)])


def resolve_model(params=None, config: unet.UNetConfig | None = None):
    """``(params, config)``: the caller's, else the weights bundled with the package."""
    if params is not None:
        return params, (unet.UNetConfig() if config is None else config)
    bundled = weights.bundled_model()
    if bundled is None:
        raise ValueError(
            "no trained weights are bundled with this version of jaxdenoise: pass params=... "
            "(a trained model: jaxdenoise.weights.load_model(path); or, for an untrained network, "
            "jaxdenoise.unet.init_params(jax.random.key(0), jaxdenoise.unet.UNetConfig()))"
        )
    return bundled


def denoise(
    mesh_in: trimesh.Trimesh,
    params=None,
    config: unet.UNetConfig | None = None,
    options: DenoiseOptions | None = None,
) -> trimesh.Trimesh:
    """Denoises a triangle mesh, keeping its sharp features.

    Args:
      mesh_in: the noisy mesh; never modified.
      params: network parameters; by default the weights bundled with the package (see
        :mod:`jaxdenoise.weights`).
      config: the network's configuration; must match ``params`` (default ``UNetConfig()``).
      options: iterations, patch size, graph kind, seed, frame averaging and the refinement after
        the vertex update (:class:`DenoiseOptions`).

    Returns:
      A new mesh with the caller's faces in the caller's order and the caller's vertex
      numbering; duplicate vertices (UV seams) move together.

    Raises:
      ValueError: for input no result can be computed for (see :func:`jaxdenoise.mesh.prepare`).
    """
    params, config = resolve_model(params, config)
    options = DenoiseOptions() if options is None else options
    prepared = mesh.prepare(mesh_in)
    enable_compilation_cache()
    if config.multi_scale:  # paper 6.5: every level's normals, the coarsest first
        levels = predict_multiscale(prepared, params, config, options)
        vertices = vertex_update.multiscale_update(prepared.vertices, prepared.faces, levels.normals,
                                                   levels.clusters, options.multiscale_iterations)
    else:
        normals = predict_normals(prepared, params, config, options)
        vertices = vertex_update.update_vertices(prepared.vertices, prepared.faces, normals,
                                                 iterations=options.iterations)
    vertices = refine_result(vertices, prepared.faces, options)
    return prepared.to_trimesh(vertices, np.asarray(mesh_in.faces))


def refine_result(vertices: np.ndarray, faces: np.ndarray, options: DenoiseOptions) -> np.ndarray:
    """The step after the vertex update that ``options.refinement`` names (prepared coordinates)."""
    if options.refinement == "bilateral":
        return refinement.refine(vertices, faces, **refinement.REFINEMENT)
    if options.refinement == "adaptive":
        return refinement.refine_adaptive(vertices, faces)
    return vertices
