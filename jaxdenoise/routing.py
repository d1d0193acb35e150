"""Which networks denoise a mesh: the bundled default picks them by how noisy the input reads.

No one network of this project is best at every noise level (``experiments/FINDINGS.md``, "The
research program for creases"). A network that keeps clean creases exactly is best at low noise
and behind at n3; a short stage from the bundled model is best at n2; that stage followed by a
second network (a cascade, as GCN-Denoiser cascades networks; trained on the bundled model's
output) is best at n3 and beyond. So
the default reads the input's noise first (:func:`jaxdenoise.noise_level.noise_channel`: near 0
on a clean mesh, about 1 at the paper's n2) and sends the mesh down one route:

    reading < 0.7          low:    the crease network
    0.7 <= reading < 1.1   middle: the short stage
    1.1 <= reading         high:   the short stage, the vertex update, then the second network

The cuts come from the training meshes' readings, which separate the levels (n2 0.82-1.03, n3
1.18-1.41; ``bench_noise_channel``), not from the test set. Each route ends with the adaptive
refinement that did best for its output on its level's training cases, leaving a mesh out
(``refinement_by_route.json``): the low and middle routes keep denoise's rule, the high route has
its own. A caller's own network (``params``) is one route of one stage.
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass

from jaxdenoise import noise_level, refinement, unet, weights

# The adaptive refinement chosen for the high route's output on the training meshes at n3, the
# only level whose readings take that route there
# (benchmarks/results/refinement_train_n3_control_then_cascade.json; a test ties the two). It
# differs from denoise's rule in its general setting's 15 vertex iterations: after two networks,
# strong noise still leaves the vertices more to settle.
CASCADE_ADAPTIVE = dict(threshold=0.422, flat=refinement.ADAPTIVE["flat"],
                        general=dict(refinement.ADAPTIVE["general"], vertex_iterations=15))


@dataclass(frozen=True)
class Route:
    """One way through the pipeline: readings in ``[previous route's below, below)`` take it.

    Attributes:
      name: how results and progress name it.
      below: the reading it ends at (inf for the last route).
      files: bundled model files in ``jaxdenoise/weights/``, run in turn, each network followed by
        the vertex update; the next one sees the mesh the previous one left.
      adaptive: the adaptive refinement's threshold and settings for this route's output.
    """
    name: str
    below: float
    files: tuple[str, ...]
    adaptive: dict


ROUTES = (
    Route("low", 0.7, ("low_noise.msgpack",), refinement.ADAPTIVE),
    Route("middle", 1.1, ("middle_noise.msgpack",), refinement.ADAPTIVE),
    Route("high", math.inf, ("middle_noise.msgpack", "high_noise_second.msgpack"), CASCADE_ADAPTIVE),
)


def route_for(reading: float, routes: tuple[Route, ...] = ROUTES) -> Route:
    """The route whose range holds ``reading`` (a reading equal to a cut goes above it)."""
    if not math.isfinite(reading) or reading < 0:
        raise ValueError(f"a noise reading is a number >= 0, got {reading!r}")
    return next(route for route in routes if reading < route.below)


def route_of(vertices, faces, sigma: float | None = None) -> Route:
    """The route of a mesh (prepared, :func:`jaxdenoise.mesh.prepare`) by its noise reading;
    ``sigma``: its :func:`jaxdenoise.noise_level.noise_sigma`, where the caller has it."""
    return route_for(noise_level.noise_channel(vertices, faces, sigma))


def stages(route: Route) -> tuple[tuple[dict, unet.UNetConfig], ...]:
    """``(params, config)`` of each of the route's networks, in the order they run."""
    return tuple(_bundled(name) for name in route.files)


@functools.lru_cache(maxsize=None)
def _bundled(name: str) -> tuple[dict, unet.UNetConfig]:
    # Each file is read once per process: a folder of meshes takes the same routes again.
    return weights.bundled_file_model(name)


def hashes() -> dict[str, str]:
    """``{file: SHA-256}`` of every route's networks: what a result of the default records, so
    that it is quoted only for these very files."""
    return {name: weights.sha256_of_bundled_file(name) for route in ROUTES for name in route.files}


def described() -> list[dict]:
    """Every route as a result of the default records it (JSON): the readings it takes, its files
    and its refinement. With :func:`hashes`, the whole pipeline: a result is quoted only where
    both match what is shipped, so a changed cut or refinement retires the numbers measured before
    it as a changed file does."""
    return [{"name": route.name, "below": route.below if math.isfinite(route.below) else None,
             "files": list(route.files), "adaptive": route.adaptive} for route in ROUTES]


def is_current(record: dict) -> bool:
    """Whether a result's record of the default (its ``sha256`` and ``routes``) is the pipeline
    shipped now."""
    as_json = lambda x: json.dumps(x, sort_keys=True)  # noqa: E731 (tuples and lists alike)
    return (as_json(record.get("sha256")) == as_json(hashes())
            and as_json(record.get("routes")) == as_json(described()))
