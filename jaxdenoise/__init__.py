"""jaxdenoise: feature-preserving mesh denoising with facet graph convolutions, in JAX.

A reimplementation of Armando, Franco and Boyer, "Mesh Denoising with Facet Graph Convolutions".
The flow, each step a module of its own (:func:`denoise` runs all of it)::

    mesh.prepare -> features (facet_graph, coarsening, graph) -> unet (FeaSt)
         -> vertex_update (Sun et al.) -> refinement (bilateral; not in the paper) -> caller's frame

Names are loaded on first use, so ``import jaxdenoise`` (and the command line's ``--help``) does
not import JAX. The evaluation modules (``jaxdenoise.noise``, ``metrics``, ``baselines``, ...) are
imported by name, never through the package.
"""

from importlib import import_module

__version__ = "0.1.0"

# public name -> module that defines it
_EXPORTS = {
    "denoise": "pipeline",
    "DenoiseOptions": "options",
    "predict_normals": "pipeline",
    "enable_compilation_cache": "pipeline",
    "update_vertices": "vertex_update",
    "multiscale_update": "vertex_update",
    "refine": "refinement",
    "refine_adaptive": "refinement",
    "load_mesh": "io",
    "save_mesh": "io",
    "MeshError": "mesh",
    "MeshWarning": "mesh",
    "PreparedMesh": "mesh",
    "prepare": "mesh",
    "UNetConfig": "unet",
    "init_params": "unet",
    "load_model": "weights",
    "save_model": "weights",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        value = getattr(import_module(f"jaxdenoise.{_EXPORTS[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'jaxdenoise' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))
