"""The first stage of a cascade: training a second network on what a first one leaves.

Not in the paper (issue 26's arm 4). GCN-Denoiser (Shen et al. 2022) cascades networks, each one
taking the mesh that the previous one and a vertex update produced. With
``TrainConfig.cascade_from`` naming a trained model, every example's noisy input (training and
validation alike, and a clean input too) is first denoised the way :func:`jaxdenoise.denoise`
would run that model without its refinement: its network, then the vertex update. The network
being trained then learns to correct the first stage's output, the job that the hand-made
refinement (:mod:`jaxdenoise.refinement`) does today.

The first stage sees a training patch as a mesh of its own (as a patch of :func:`denoise` sees
only its faces): only the patch's vertices move, each by the patch's faces alone. It runs the
network as :func:`jaxdenoise.pipeline.predict_normals` does on a mesh of one patch, with the
product's graph kind, seed and no frame averaging (training never imports the pipeline).
"""

from __future__ import annotations

import functools
import os
from functools import partial

import jax
import numpy as np
import trimesh

from jaxdenoise import features, graph, mesh, noise_level, patches, unet, vertex_update, weights
from jaxdenoise.options import DENOISE_ITERATIONS, DenoiseOptions

Stage = tuple  # (params, jaxdenoise.unet.UNetConfig)
_INFERENCE = DenoiseOptions()  # the graph kind and seed that denoise uses


@functools.lru_cache(maxsize=4)
def load_stage(path: str | os.PathLike) -> Stage:
    """``(params, network)`` of the model file at ``path`` (a run loads its first stage once)."""
    return weights.load_model(path)


def first_stage(noisy: np.ndarray, faces: np.ndarray, face_ids: np.ndarray | None, stage: Stage,
                iterations: int = DENOISE_ITERATIONS) -> np.ndarray:
    """``noisy [n_vertex, 3]`` with the vertices of ``faces[face_ids]`` (every face when None)
    moved by the stage's network and ``iterations`` of the vertex update; a new array, every other
    vertex as it was. The same steps as ``denoise(..., DenoiseOptions(refinement="none",
    noise_bound=None))`` on that (sub)mesh, when it fits in one of denoise's patches."""
    params, network = stage
    noisy = np.asarray(noisy, dtype=np.float64)
    if face_ids is None:
        sub_vertices, sub_faces, vertex_ids = noisy, np.asarray(faces), np.arange(len(noisy))
    else:
        sub_vertices, sub_faces, vertex_ids = patches.submesh(noisy, np.asarray(faces), face_ids)
    prepared = mesh.prepare(trimesh.Trimesh(vertices=sub_vertices, faces=sub_faces, process=False))
    prepared = prepared.without_repeated_faces()
    out = noisy.copy()
    if prepared.too_small or prepared.border.all():  # denoise leaves such a mesh as it is
        return out
    inputs = features.network_inputs(prepared.vertices, prepared.faces, _INFERENCE.graph_kind, _INFERENCE.seed,
                                     prepared.border if network.border_channel else None,
                                     noise_level.noise_channel(prepared.vertices, prepared.faces)
                                     if network.noise_channel else None)
    predicted = np.asarray(_apply(params, inputs.features, graph.to_device(inputs.hierarchy), network))
    normals = np.empty((len(inputs.order), 3))
    normals[inputs.order] = predicted[: len(inputs.order)]
    moved = vertex_update.update_vertices(prepared.vertices, prepared.faces, normals, iterations=iterations)
    out[vertex_ids] = prepared.to_trimesh(np.asarray(moved), sub_faces, sub_vertices).vertices
    return out


@partial(jax.jit, static_argnames="network")
def _apply(params, inputs, hierarchy, network):
    # As inference runs it: no recomputation (it saves memory in reverse mode only).
    return unet.apply(params, inputs, hierarchy, network.replace(checkpoint=False))


def check_stage(path: str) -> None:
    """Refuses a first stage that cannot run: a missing file, or a multi-scale network (whose
    vertex update is another one)."""
    if not os.path.isfile(path):
        raise ValueError(f"cascade_from: no model file at {path}")
    _, first = load_stage(path)
    if first.multi_scale:
        raise ValueError(f"cascade_from: {path} holds a multi-scale network; a cascade's first stage must be a "
                         f"single-scale one")
