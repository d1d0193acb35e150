"""How a mesh is denoised: :class:`DenoiseOptions` and the constants it rests on.

Kept apart from :mod:`jaxdenoise.pipeline` and free of JAX, so the command line can show its
defaults and check its arguments without loading JAX.
"""

from __future__ import annotations

from dataclasses import dataclass

# The paper's vertex-update iterations (section 6.3) and its multi-scale schedule from the
# coarsest level to the finest (7.4).
PAPER_ITERATIONS = 60
PAPER_MULTISCALE_ITERATIONS = (80, 20, 20)

# What may follow the vertex update (jaxdenoise.refinement).
REFINEMENTS = ("adaptive", "bilateral", "none")

# Vertex-update iterations of denoise: the paper runs 60 for its network (section 6.3); for the
# bundled network fewer move the vertices less towards its normals' errors. Chosen on the training
# meshes (benchmarks/results/inference_options_train.json), as the baselines choose theirs.
DENOISE_ITERATIONS = 15

FRAME_AVERAGING = ("none", "signs")

# Do no harm (jaxdenoise.noise_level): a vertex moves by at most this many estimated standard
# deviations of the input's noise. The smallest of the multiples tried that leaves the results on
# noisy training meshes as they are (python -m benchmarks.bench_noise_bound, noise_bound.json);
# what it does to clean meshes: benchmarks/results/clean.json.
NOISE_BOUND = 4.0


@dataclass(frozen=True)
class DenoiseOptions:
    """How a mesh is denoised.

    Attributes:
      iterations: vertex-update iterations (the paper's is 60).
      multiscale_iterations: for a multi-scale network, the iterations of eq. 10 per level from
        the coarsest to the finest (paper 7.4: 80, 20, 20); ``iterations`` is then unused.
      patch_faces: meshes above this many faces are processed in overlapping breadth-first
        patches of at most this size (paper 6.2), which bounds memory whatever the mesh size.
      halo_rings: rings of facet-graph neighbours around each patch's core, so that every core
        face sees (nearly) the context it would see in the whole mesh.
      graph_kind: ``"extended"`` (faces sharing a vertex, paper 5.1) or ``"dual"``.
      seed: seeds the Graclus visiting order and the patch seeds; fixed for reproducibility.
      frame_averaging: ``"none"`` (one pass) or ``"signs"``: the unit normals of four passes,
        one per right-handed sign choice of the principal axes (:data:`jaxdenoise.frame.AXIS_SIGNS`),
        averaged, which removes the arbitrary choice of those signs (frame averaging, Puny et al.
        2022); without a principal-axis frame, the same four turns of the input's axes.
      refinement: what follows the vertex update (:mod:`jaxdenoise.refinement`, not in the
        paper): ``"adaptive"`` (bilateral normal filtering and another vertex update, stronger
        on mostly flat meshes), ``"bilateral"`` (one setting for every mesh) or ``"none"``
        (the paper's pipeline).
      noise_bound: do no harm: each vertex ends at most this many times the input's estimated
        noise (:func:`jaxdenoise.noise_level.noise_sigma`, from the mesh alone) from where it
        started, so a clean or nearly clean mesh comes back nearly unchanged; None turns it off.
    """

    iterations: int = DENOISE_ITERATIONS
    multiscale_iterations: tuple[int, ...] = PAPER_MULTISCALE_ITERATIONS
    patch_faces: int = 120_000
    halo_rings: int = 8
    graph_kind: str = "extended"
    seed: int = 0
    frame_averaging: str = "none"
    refinement: str = "adaptive"
    noise_bound: float | None = NOISE_BOUND

    def __post_init__(self):
        if self.refinement not in REFINEMENTS:
            raise ValueError(f"refinement must be one of {REFINEMENTS}, got {self.refinement!r}")
        if self.frame_averaging not in FRAME_AVERAGING:
            raise ValueError(f"frame_averaging must be one of {FRAME_AVERAGING}, got {self.frame_averaging!r}")
        bound = self.noise_bound
        if bound is not None and (isinstance(bound, bool) or not isinstance(bound, (int, float)) or not bound >= 0
                                  or bound == float("inf")):
            raise ValueError(f"noise_bound must be a finite number >= 0 or None, got {bound!r}")
