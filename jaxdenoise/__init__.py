"""jaxdenoise: feature-preserving mesh denoising with facet graph convolutions, in JAX.

A reimplementation of Armando, Franco and Boyer, "Mesh Denoising with Facet Graph Convolutions".
The flow, each step a module of its own::

    mesh.prepare -> facet_graph -> coarsening (Graclus) -> graph (padding) -> unet (FeaSt)
         -> vertex_update (Sun et al.) -> refinement (bilateral, adaptive; not in the paper)
         -> back to the caller's frame

:func:`denoise` runs all of it; :func:`predict_normals` and :func:`update_vertices` are its two
halves, :func:`refine_adaptive` (the default) and :func:`refine` the step after them.
"""

from jaxdenoise import baselines, datasets, metrics, procedural, weights
from jaxdenoise.io import load_mesh, save_mesh
from jaxdenoise.noise import LEVELS, add_noise
from jaxdenoise.refinement import refine, refine_adaptive
from jaxdenoise.pipeline import DenoiseOptions, denoise, enable_compilation_cache, predict_normals
from jaxdenoise.mesh import MeshError, PreparedMesh, prepare
from jaxdenoise.unet import UNetConfig, init_params
from jaxdenoise.vertex_update import multiscale_update, update_vertices

__version__ = "0.1.0"

__all__ = [
    "LEVELS",
    "add_noise",
    "baselines",
    "datasets",
    "load_mesh",
    "metrics",
    "procedural",
    "save_mesh",
    "DenoiseOptions",
    "MeshError",
    "PreparedMesh",
    "UNetConfig",
    "denoise",
    "enable_compilation_cache",
    "init_params",
    "multiscale_update",
    "predict_normals",
    "refine",
    "refine_adaptive",
    "prepare",
    "update_vertices",
    "weights",
]
