"""From a ``trimesh.Trimesh`` to a denoised one: the whole pipeline in one place.

    prepare (validate, merge, normalise) -> features (Morton order, Graclus hierarchy, padding)
         -> jit U-Net (per patch on large meshes) -> vertex update -> refinement
         -> noise bound (do no harm) -> caller's frame

Numpy does everything whose sizes depend on the data; JAX sees padded, bucketed shapes only.
"""

from __future__ import annotations

import dataclasses
import os
import warnings
from concurrent.futures import ThreadPoolExecutor
from functools import partial
from pathlib import Path
from typing import Callable, NamedTuple

import jax
import numpy as np
import trimesh

from jaxdenoise import (facet_graph, features, frame, graph, mesh, noise_level, patches, refinement, routing, unet,
                        vertex_update, view, weights)
from jaxdenoise.options import DENOISE_ITERATIONS, FRAME_AVERAGING, DenoiseOptions

__all__ = ["DENOISE_ITERATIONS", "FRAME_AVERAGING", "DenoiseOptions", "MultiScaleNormals", "Progress", "apply_network",
           "averaged_outputs", "denoise", "enable_compilation_cache", "network_stage", "predict_multiscale",
           "predict_normals", "route_taken", "viewing_rays"]

Progress = Callable[[str, int, int], None]
"""``progress(stage, done, total)``: see :func:`denoise`."""

def denoise(
    mesh_in: trimesh.Trimesh,
    params=None,
    config: unet.UNetConfig | None = None,
    options: DenoiseOptions | None = None,
    *,
    progress: Progress | None = None,
) -> trimesh.Trimesh:
    """Denoises a triangle mesh, keeping its sharp features.

    Args:
      mesh_in: the noisy mesh; never modified.
      params: network parameters; by default the bundled default, whose networks the input's
        noise reading picks (:mod:`jaxdenoise.routing`, :func:`route_taken`).
      config: the network's configuration; must match ``params`` (default ``UNetConfig()``);
        only with ``params``.
      options: iterations, patch size, graph kind, seed, frame averaging, refinement, the
        noise bound (do no harm) and, for a scan from one depth map, its view direction or
        camera: every vertex then moves only along its viewing ray (paper 7.3).
      progress: called as ``progress(stage, done, total)`` as the work goes: ``"prepare"`` (1 of
        1) once the mesh is checked and normalised, ``"network"`` after each patch (``total``
        patches; its inputs and graphs included), then ``"vertex update"``, ``"refinement"``
        and ``"noise bound"`` (1 of 1) as each ends; for progress bars and stage timings.

    Returns:
      A new mesh with the caller's faces in the caller's order and the caller's vertex
      numbering; duplicate vertices (UV seams) move together.

    Raises:
      MeshError (a ValueError): input no result can be computed for (:func:`jaxdenoise.mesh.prepare`),
        and a camera at a vertex (it has no viewing ray); ValueError: a ``config`` without ``params``.

    A mesh returned as it is, with a :class:`~jaxdenoise.mesh.MeshWarning`: one too small for
    the network, and one whose every face has an edge on its boundary (a strip one triangle
    wide, scattered triangles: the loose fringe of a scan), which has no surface inside.
    """
    # The bundled default is routed by the input's noise reading (jaxdenoise.routing); a caller's
    # own network is one route of one stage.
    routed = params is None
    if routed and config is not None:  # it would be ignored: the routes bring their own networks
        raise ValueError("denoise got a config but no params: a config describes the caller's own network, so pass "
                         "its params too, or neither for the bundled default")
    if not routed:
        params, config = weights.resolve(params, config)
    options = DenoiseOptions() if options is None else options
    report = progress or (lambda stage, done, total: None)
    # Each face once: copies add nothing and would crowd the network's neighbourhoods.
    prepared = mesh.prepare(mesh_in).without_repeated_faces()
    if prepared.too_small:  # prepare warned (MeshWarning): no part is large enough for the network
        return _unchanged(mesh_in)
    rays = viewing_rays(prepared, options)
    if prepared.border.all():
        warnings.warn(f"every one of the mesh's {prepared.n_faces} faces has an edge on its boundary, so there is no "
                      f"surface inside them to denoise; it is returned unchanged", mesh.MeshWarning, stacklevel=2)
        return _unchanged(mesh_in)
    report("prepare", 1, 1)
    enable_compilation_cache()
    # What needs only the input (the noise estimate of the bound, the graphs of the refinement)
    # runs on a second thread while the network runs: JAX computes asynchronously, and numpy
    # releases the interpreter in its heavy loops, so the two overlap on a multi-core machine.
    with ThreadPoolExecutor(max_workers=1) as pool:
        # The route and a network with the noise channel need the estimate first; the bound then
        # reuses it.
        needed = options.noise_bound is not None or routed or config.noise_channel
        sigma = pool.submit(noise_level.noise_sigma, prepared.vertices, prepared.faces) if needed else None
        graphs = pool.submit(facet_graph.extended_and_dual, prepared.faces) if options.refinement != "none" else None
        if routed:
            route = routing.route_of(prepared.vertices, prepared.faces, sigma.result())
            networks, adaptive = routing.stages(route), route.adaptive
        else:
            networks, adaptive = ((params, config),), refinement.ADAPTIVE
        known = sigma.result() if networks[0][1].noise_channel else None
        if not routed and config.multi_scale:  # paper 6.5: every level's normals, the coarsest first
            levels = predict_multiscale(prepared, params, config, options, progress=progress, sigma=known)
            vertices = vertex_update.multiscale_update(prepared.vertices, prepared.faces, levels.normals,
                                                       levels.clusters, options.multiscale_iterations, direction=rays)
        else:
            seen = prepared
            # Each network sees the mesh the one before it and the update left (a cascade); only
            # the first sees the input, whose noise estimate is known.
            for k, (stage_params, stage_config) in enumerate(networks):
                seen = network_stage(seen, stage_params, stage_config, options, progress=progress,
                                     sigma=known if k == 0 else None, direction=rays)
            vertices = seen.vertices
        report("vertex update", 1, 1)
        # The rays hold for the refinement too: a depth map's vertex is known across its ray. The
        # noise bound only shortens each displacement, so it keeps vertices on their rays as well.
        vertices = refinement.run(options.refinement, vertices, prepared.faces,
                                  graphs=None if graphs is None else graphs.result(), direction=rays,
                                  adaptive=adaptive)
        report("refinement", 1, 1)
        if options.noise_bound is not None:  # do no harm: no vertex moves further than the input's noise explains
            vertices = noise_level.bound_displacement(prepared.vertices, prepared.faces, vertices, options.noise_bound,
                                                      sigma=sigma.result())
            report("noise bound", 1, 1)
    # Vertices on no face and in parts too small for the network come back exactly as they were.
    return prepared.to_trimesh(vertices, np.asarray(mesh_in.faces), np.asarray(mesh_in.vertices))


def route_taken(mesh_in: trimesh.Trimesh) -> routing.Route:
    """The route ``denoise(mesh_in)`` takes with the bundled default: its reading of the mesh as
    denoise prepares it (each face once)."""
    prepared = mesh.prepare(mesh_in).without_repeated_faces()
    return routing.route_of(prepared.vertices, prepared.faces)


def network_stage(prepared: mesh.PreparedMesh, params, config: unet.UNetConfig, options: DenoiseOptions, *,
                  progress: Progress | None = None, sigma: float | None = None,
                  direction: np.ndarray | None = None) -> mesh.PreparedMesh:
    """``prepared`` with its vertices where one network and ``options.iterations`` of the vertex
    update leave them: one stage of a route (a cascade's next network sees this). The faces, their
    order and the frame stay ``prepared``'s; ``progress``, ``sigma``: as in :func:`predict_normals`;
    ``direction``: viewing rays the update keeps each vertex on."""
    normals = predict_normals(prepared, params, config, options, progress=progress, sigma=sigma)
    moved = vertex_update.update_vertices(prepared.vertices, prepared.faces, normals, iterations=options.iterations,
                                          direction=direction)
    return dataclasses.replace(prepared, vertices=np.asarray(moved))


def _unchanged(mesh_in: trimesh.Trimesh) -> trimesh.Trimesh:
    return trimesh.Trimesh(np.array(mesh_in.vertices, dtype=np.float64), np.array(mesh_in.faces), process=False)


def viewing_rays(prepared: mesh.PreparedMesh, options: DenoiseOptions) -> np.ndarray | None:
    """``[n_vertex, 3]`` unit viewing rays of the prepared mesh's vertices from
    ``options.view_direction`` or ``options.camera`` (given in the caller's frame), or None.

    :func:`jaxdenoise.mesh.prepare` only translates and scales uniformly, which keeps directions,
    so a view direction needs no change; a camera position is mapped as the vertices are. (The
    principal-axis frame of :mod:`jaxdenoise.frame` turns the network's inputs alone, never the
    vertex update's coordinates.)
    """
    n_vertex = len(prepared.vertices)
    if options.view_direction is not None:
        return view.unit_directions(options.view_direction, n_vertex)
    if options.camera is None:
        return None
    camera = (np.asarray(options.camera, dtype=np.float64) - prepared.centre) / prepared.scale
    used = np.zeros(n_vertex, dtype=bool)
    used[prepared.faces.reshape(-1)] = True
    return view.camera_rays(prepared.vertices, camera, used)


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
    # Every program, not only those that took over a second to compile: on a fast machine the
    # vertex update compiles in less and would be compiled again in every new process.
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    return chosen


@partial(jax.jit, static_argnames="config")
def apply_network(params, features_padded, hierarchy, config, frame_rotation=None):
    """:func:`jaxdenoise.unet.apply` jitted once per network config and padded shape; for
    inference, so without ``config.checkpoint``'s recomputation (it saves memory in reverse mode
    only, and costs tracing and lowering time in every new process)."""
    config = config.replace(checkpoint=False)
    return unet.apply(params, features_padded, hierarchy, config, frame_rotation=frame_rotation)


def averaged_outputs(params, config: unet.UNetConfig, inputs: features.NetworkInputs, options: DenoiseOptions):
    """The network's output for one (sub)mesh, averaged over the orientations of its frame that
    ``options.frame_averaging`` names: ``[n_pad, 3]`` unit normals, or a tuple of them per level."""
    hierarchy = graph.to_device(inputs.hierarchy)
    if options.frame_averaging == "none":
        return apply_network(params, inputs.features, hierarchy, config)
    total = None
    for rotation in frame.AXIS_SIGNS:
        out = apply_network(params, inputs.features, hierarchy, config, rotation)
        out = out if isinstance(out, tuple) else (out,)
        total = list(out) if total is None else [t + o for t, o in zip(total, out)]
    # Padding rows stay zero; the floor keeps a degenerate row finite.
    averaged = [t / np.maximum(np.linalg.norm(t, axis=-1, keepdims=True), 1e-12) for t in map(np.asarray, total)]
    return tuple(averaged) if config.multi_scale else averaged[0]


def _inputs(vertices, faces, options: DenoiseOptions, border, noise=None) -> features.NetworkInputs:
    return features.network_inputs(vertices, faces, options.graph_kind, options.seed, border, noise)


def _border(prepared: mesh.PreparedMesh, config: unet.UNetConfig) -> np.ndarray | None:
    """The border channel of the whole mesh (None without one): patches take their slice of it, so
    a face on a patch's outline alone is not marked."""
    return prepared.border if config.border_channel else None


def _noise(prepared: mesh.PreparedMesh, config: unet.UNetConfig, sigma: float | None) -> float | None:
    """The noise channel of the whole mesh (None without one), from its noise estimate ``sigma``
    where the caller has it: every patch gets the same, as the noise is the mesh's."""
    return noise_level.noise_channel(prepared.vertices, prepared.faces, sigma) if config.noise_channel else None


def _slice(border, face_ids):
    return None if border is None else border[face_ids]


def _dispatch(params, config, vertices, faces, options: DenoiseOptions, border=None, noise=None):
    """Starts the network on one (sub)mesh (``border [n_face]`` and ``noise``: its border and
    noise channels, where the network has them); returns ``(inputs, output)``, the output still
    being computed (JAX dispatches asynchronously), so the caller can prepare the next patch
    meanwhile."""
    inputs = _inputs(vertices, faces, options, border, noise)
    return inputs, averaged_outputs(params, config, inputs, options)


def _in_caller_order(inputs: features.NetworkInputs, out) -> np.ndarray:
    """Network normals ``[n_face, 3]`` in the (sub)mesh's own face order (waits for ``out``)."""
    out = np.asarray(out)
    normals = np.empty((len(inputs.order), 3))
    normals[inputs.order] = out[: len(inputs.order)]
    return normals


def _patches_of(prepared: mesh.PreparedMesh, options: DenoiseOptions):
    g = facet_graph.facet_graph(prepared.faces, kind=options.graph_kind)
    return patches.make_patches(g, options.patch_faces, options.halo_rings, seed=options.seed)


def predict_normals(
    prepared: mesh.PreparedMesh, params, config: unet.UNetConfig | None = None, options: DenoiseOptions | None = None,
    *, progress: Progress | None = None, sigma: float | None = None,
) -> np.ndarray:
    """Denoised unit face normals ``[n_face, 3]`` of a prepared mesh, by patches where it is large
    (``progress("network", k, n_patches)`` after each, as in :func:`denoise`). ``sigma``: the
    mesh's :func:`jaxdenoise.noise_level.noise_sigma` where the caller has it (a network with the
    noise channel needs it; it is estimated here otherwise)."""
    config = unet.UNetConfig() if config is None else config
    options = DenoiseOptions() if options is None else options
    report = progress or (lambda stage, done, total: None)
    border, noise = _border(prepared, config), _noise(prepared, config, sigma)
    if prepared.n_faces <= options.patch_faces:
        normals = _in_caller_order(*_dispatch(params, config, prepared.vertices, prepared.faces, options, border,
                                              noise))
        report("network", 1, 1)
        return normals
    normals = np.zeros((prepared.n_faces, 3))
    cut = _patches_of(prepared, options)
    running = None  # (patch, inputs, output): the network runs on it while the next one's inputs are built

    def finish(patch, inputs, out):
        normals[patch.face_ids[patch.core_mask]] = _in_caller_order(inputs, out)[patch.core_mask]

    for k, patch in enumerate(cut):
        sub_vertices, sub_faces, _ = patches.submesh(prepared.vertices, prepared.faces, patch.face_ids)
        started = (patch, *_dispatch(params, config, sub_vertices, sub_faces, options, _slice(border, patch.face_ids),
                                     noise))
        if running is not None:
            finish(*running)
            report("network", k, len(cut))
        running = started
    finish(*running)
    report("network", len(cut), len(cut))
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


def _predict_one_multiscale(params, config, vertices, faces, options: DenoiseOptions, border=None,
                            noise=None) -> MultiScaleNormals:
    inputs = _inputs(vertices, faces, options, border, noise)
    outputs = averaged_outputs(params, config, inputs, options)
    counts = [int(np.asarray(g.node_mask).sum()) for g in inputs.hierarchy.graphs]
    levels = [np.asarray(o, dtype=np.float64)[:n] for o, n in zip(outputs, counts)]
    clusters = [np.asarray(c)[:n] for c, n in zip(inputs.hierarchy.clusters, counts)]
    # Rows of level 0 follow the Morton order of the faces: back to the caller's.
    face_normals, face_cluster = np.empty_like(levels[0]), np.empty_like(clusters[0])
    face_normals[inputs.order], face_cluster[inputs.order] = levels[0], clusters[0]
    return MultiScaleNormals([face_normals, levels[1], levels[2]], [face_cluster, clusters[1]])


def predict_multiscale(
    prepared: mesh.PreparedMesh, params, config: unet.UNetConfig, options: DenoiseOptions | None = None,
    *, progress: Progress | None = None, sigma: float | None = None,
) -> MultiScaleNormals:
    """The normals of every level of a multi-scale network, by patches where the mesh is large.

    With patches, each patch's clusters keep their own numbers, offset past those of the patches
    before; a cluster cut by the edge of a patch's core keeps only its core faces. The result is
    one partition of the whole mesh per level, which is all eq. 9-10 need.
    """
    if not config.multi_scale:
        raise ValueError("predict_multiscale needs a network with multi_scale=True")
    options = DenoiseOptions() if options is None else options
    report = progress or (lambda stage, done, total: None)
    border, noise = _border(prepared, config), _noise(prepared, config, sigma)
    if prepared.n_faces <= options.patch_faces:
        levels = _predict_one_multiscale(params, config, prepared.vertices, prepared.faces, options, border, noise)
        report("network", 1, 1)
        return levels
    face_normals = np.zeros((prepared.n_faces, 3))
    face_cluster = np.zeros(prepared.n_faces, dtype=np.int64)
    level1, level2, level1_cluster = [], [], []
    offset1 = offset2 = 0
    cut = _patches_of(prepared, options)
    for k, patch in enumerate(cut):
        sub_vertices, sub_faces, _ = patches.submesh(prepared.vertices, prepared.faces, patch.face_ids)
        out = _predict_one_multiscale(params, config, sub_vertices, sub_faces, options, _slice(border, patch.face_ids),
                                      noise)
        core = patch.core_mask
        face_normals[patch.face_ids[core]] = out.normals[0][core]
        face_cluster[patch.face_ids[core]] = out.clusters[0][core] + offset1
        level1.append(out.normals[1])
        level2.append(out.normals[2])
        level1_cluster.append(out.clusters[1] + offset2)
        offset1 += out.normals[1].shape[0]
        offset2 += out.normals[2].shape[0]
        report("network", k + 1, len(cut))
    return MultiScaleNormals([face_normals, np.concatenate(level1), np.concatenate(level2)],
                             [face_cluster, np.concatenate(level1_cluster)])
