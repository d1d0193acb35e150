"""Classic denoisers behind one interface, and a fair parameter search for each.

Every baseline is a :class:`Baseline`: ``baseline(mesh, **params)`` takes a ``trimesh.Trimesh``
(or ``(vertices, faces)``) and returns a new ``trimesh.Trimesh`` with the same faces and vertex
order; the input is never modified. ``baseline.defaults`` are the parameters used when none are
given, ``baseline.grid`` the documented search grid (each list in increasing order),
``baseline.available()`` says whether its optional dependency is installed (``baseline.missing``
says what is missing).

==================  =========================================================================
``bilateral``       Bilateral normal filtering (Zheng et al. 2011) on the facet graph, then the
                    vertex update of Sun et al. 2007 (``jaxdenoise.vertex_update``).
``laplacian``       ``trimesh.smoothing.filter_laplacian`` (on a copy, with :func:`umbrella_operator`).
``taubin``          ``trimesh.smoothing.filter_taubin`` (on a copy, with :func:`umbrella_operator`).
``hc``              ``trimesh.smoothing.filter_humphrey`` (HC Laplacian, on a copy, with
                    :func:`umbrella_operator`).
``meshlab_two_step``  pymeshlab ``apply_coord_two_steps_smoothing`` (optional, GPL-3).
``sd_filter``       The Debian ``meshsdfilter-tools`` ``MeshDenoiser`` (Zhang et al. 2015), run
                    as a subprocess (optional).
==================  =========================================================================

:func:`tune` searches ``baseline.grid`` (the whole product when small, else coarse grid, coordinate
search and a diagonal polish) on training pairs at one noise level and keeps the parameters with
the lowest mean angular error, so that each baseline is compared at its best; it reports which
chosen values sit on an end of their grid list.
"""

from __future__ import annotations

import importlib.util
import itertools
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
import scipy.sparse
import trimesh

from jaxdenoise.filtering import bilateral_normals
from jaxdenoise.mesh import unique_edges
from jaxdenoise.metrics import as_arrays, mean_angular_error, vertex_distance
from jaxdenoise.vertex_update import update_vertices


class BaselineUnavailable(RuntimeError):
    """An optional baseline was called but its dependency is not installed."""


@dataclass(frozen=True)
class Baseline:
    """A classic denoiser: ``baseline(mesh, **params) -> new trimesh.Trimesh``.

    Attributes:
      name: registry key.
      function: ``(vertices [V, 3], faces [F, 3], **params) -> vertices [V, 3]``.
      defaults: parameters used when a call gives none.
      grid: the search grid of :func:`tune`, ``{parameter: [values]}`` (a subset of defaults' keys).
      description: one line, with the reference.
      requires: what must be installed: ``("module", name)`` or ``("program", name)``, or None.
    """

    name: str
    function: Callable[..., np.ndarray]
    defaults: dict
    grid: dict
    description: str
    requires: tuple[str, str] | None = None

    @property
    def missing(self) -> str | None:
        """None when usable, else a message naming what to install."""
        if self.requires is None:
            return None
        kind, what = self.requires
        if kind == "module" and importlib.util.find_spec(what) is None:
            return f"baseline {self.name!r} needs the Python package {what!r} (optional; pip install {what})"
        if kind == "program" and shutil.which(what) is None:
            return f"baseline {self.name!r} needs the program {what!r} (optional; apt-get install meshsdfilter-tools)"
        return None

    def available(self) -> bool:
        return self.missing is None

    def __call__(self, mesh, **params) -> trimesh.Trimesh:
        if self.missing is not None:
            raise BaselineUnavailable(self.missing)
        unknown = set(params) - set(self.defaults)
        if unknown:
            raise TypeError(f"{self.name}: unknown parameters {sorted(unknown)}; known: {sorted(self.defaults)}")
        vertices, faces = as_arrays(mesh)
        new_vertices = self.function(vertices.copy(), faces.copy(), **{**self.defaults, **params})
        return trimesh.Trimesh(vertices=np.asarray(new_vertices, dtype=np.float64), faces=faces.copy(), process=False)

    def grid_points(self) -> list[dict]:
        """Every combination of the grid, as full parameter dictionaries."""
        keys = list(self.grid)
        return [{**self.defaults, **dict(zip(keys, values))} for values in itertools.product(*self.grid.values())]


# --------------------------------------------------------------------------- bilateral normal filtering


def _bilateral(vertices, faces, sigma_spatial, sigma_range, normal_iterations, vertex_iterations):
    normals = bilateral_normals(vertices, faces, sigma_spatial, sigma_range, normal_iterations)
    return update_vertices(vertices, faces, normals, iterations=int(vertex_iterations))


# --------------------------------------------------------------------------- trimesh filters


def _trimesh_copy(vertices, faces) -> trimesh.Trimesh:
    # trimesh.smoothing filters overwrite mesh.vertices: they only ever see this private copy.
    return trimesh.Trimesh(vertices=vertices.copy(), faces=faces.copy(), process=False)


def umbrella_operator(vertex_count: int, faces: np.ndarray) -> scipy.sparse.csr_matrix:
    """The umbrella operator of Laplacian, Taubin and HC smoothing: row i averages vertex i's
    neighbours (the vertices it shares an edge with), each weighed equally; a vertex on no edge
    keeps its place.

    Passed to trimesh's filters in place of their default, ``laplacian_calculation``, which (in
    trimesh 5.2) builds its equal weights from each face's directed edges: a boundary edge is seen
    from one of its ends only, so near a border rows average the wrong neighbours and the operator
    has complex eigenvalues. HC smoothing then grows without bound on a small open piece (a scan's
    fringe vertices end far outside the mesh). Seen from both ends, every edge gives an
    operator similar to a symmetric one, with real eigenvalues in [-1, 1], which is what the
    filters' papers assume.
    """
    faces = np.asarray(faces, dtype=np.int64)
    edges = unique_edges(faces)
    rows = np.concatenate([edges[:, 0], edges[:, 1]])
    cols = np.concatenate([edges[:, 1], edges[:, 0]])
    degree = np.bincount(rows, minlength=vertex_count)
    alone = np.flatnonzero(degree == 0)
    rows, cols = np.concatenate([rows, alone]), np.concatenate([cols, alone])
    weights = 1.0 / np.maximum(degree, 1)[rows]
    return scipy.sparse.csr_matrix((weights, (rows, cols)), shape=(vertex_count, vertex_count))


def _laplacian(vertices, faces, lamb, iterations, volume_constraint):
    mesh = _trimesh_copy(vertices, faces)
    # The volume constraint rescales by the enclosed volume, which only a closed surface has.
    keep_volume = bool(volume_constraint) and mesh.is_watertight
    trimesh.smoothing.filter_laplacian(mesh, lamb=lamb, iterations=int(iterations), volume_constraint=keep_volume,
                                       laplacian_operator=umbrella_operator(len(vertices), faces))
    return np.asarray(mesh.vertices)


def _taubin(vertices, faces, lamb, nu, iterations):
    mesh = _trimesh_copy(vertices, faces)
    trimesh.smoothing.filter_taubin(mesh, lamb=lamb, nu=nu, iterations=int(iterations),
                                    laplacian_operator=umbrella_operator(len(vertices), faces))
    return np.asarray(mesh.vertices)


def _hc(vertices, faces, alpha, beta, iterations):
    mesh = _trimesh_copy(vertices, faces)
    trimesh.smoothing.filter_humphrey(mesh, alpha=alpha, beta=beta, iterations=int(iterations),
                                      laplacian_operator=umbrella_operator(len(vertices), faces))
    return np.asarray(mesh.vertices)


# --------------------------------------------------------------------------- optional peers


def _meshlab_two_step(vertices, faces, smoothing_steps, normal_threshold, normal_steps, fit_steps):
    import pymeshlab

    mesh_set = pymeshlab.MeshSet()
    mesh_set.add_mesh(pymeshlab.Mesh(vertex_matrix=vertices, face_matrix=faces.astype(np.int32)))
    mesh_set.apply_coord_two_steps_smoothing(
        stepsmoothnum=int(smoothing_steps), normalthr=float(normal_threshold),
        stepnormalnum=int(normal_steps), stepfitnum=int(fit_steps),
    )
    out = np.asarray(mesh_set.current_mesh().vertex_matrix(), dtype=np.float64)
    if out.shape != vertices.shape:
        raise RuntimeError(f"pymeshlab changed the vertex count ({len(vertices)} -> {len(out)})")
    return out


# MeshDenoiser reads one "Name value" pair a line ('#' starts a comment; the name ends at the first
# space; unknown names are silently ignored). The names it knows (read from the binary's option
# table and the upstream SDFilter sources): Lambda (weight of the smoothness term: larger smooths
# more), Eta (Gaussian spatial scale, x the mean distance between adjacent face centroids; the
# neighbourhood radius is 3 Eta), Mu (Gaussian scale of the static, patch-based guidance weight),
# Nu (Gaussian scale of the dynamic, filtered-normal weight), MaxFilterIterations (inner solver,
# 100), MeshUpdateClosenessWeight, MeshUpdateIterations and OuterIterations. It normalises the
# mesh itself, so the parameters do not depend on the model's scale. The values first used here
# (Lambda 0.1-1, Eta 2.2, Mu 0.2, Nu 0.25) suit mild noise; under ours (n3: ~30 degrees of normal
# error) normal differences between neighbours are large, a small Nu treats the noise itself as
# features, and larger Lambda and Nu do better (measured on synthetic/train).
SD_DEFAULTS = dict(lam=3.0, eta=2.2, mu=0.2, nu=0.5, outer_iterations=2, update_iterations=20,
                   closeness_weight=0.001, max_filter_iterations=100)
# Each run costs seconds, so the grid is kept small: on rockerarm at n3 Eta 4 was worse than 2.2,
# Mu 0.5 worse than 0.2, and more mesh-update iterations or another closeness weight changed little.
SD_GRID = dict(lam=[0.1, 0.3, 1.0, 3.0, 10.0, 30.0], nu=[0.25, 0.5, 0.8, 1.5, 2.5], outer_iterations=[1, 2, 3, 5])


def sd_options(lam, eta, mu, nu, outer_iterations, update_iterations, closeness_weight, max_filter_iterations) -> str:
    """The text of a MeshDenoiser option file (see the note above :data:`SD_DEFAULTS`)."""
    return (
        "# written by jaxdenoise.baselines\n"
        f"Lambda {float(lam)!r}\nEta {float(eta)!r}\nMu {float(mu)!r}\nNu {float(nu)!r}\n"
        f"MaxFilterIterations {int(max_filter_iterations)}\n"
        f"MeshUpdateClosenessWeight {float(closeness_weight)!r}\nMeshUpdateIterations {int(update_iterations)}\n"
        f"OuterIterations {int(outer_iterations)}\n"
    )


def _sd_filter(vertices, faces, **params):
    from jaxdenoise.io import load_mesh, save_mesh

    options = sd_options(**params)
    with tempfile.TemporaryDirectory(prefix="jaxdenoise_sd_") as folder:
        folder = Path(folder)
        (folder / "options.txt").write_text(options)
        save_mesh(trimesh.Trimesh(vertices=vertices, faces=faces, process=False), folder / "in.obj")
        done = subprocess.run(
            ["MeshDenoiser", str(folder / "options.txt"), str(folder / "in.obj"), str(folder / "out.obj")],
            capture_output=True, text=True, timeout=1800,
        )
        if done.returncode != 0 or not (folder / "out.obj").is_file():
            raise RuntimeError(f"MeshDenoiser failed ({done.returncode}): {done.stderr.strip() or done.stdout.strip()}")
        # It echoes the options it read: a mismatch means the file format was misread.
        echoed = f"Lambda: {float(params['lam']):g}"
        if echoed not in done.stdout:
            raise RuntimeError(f"MeshDenoiser did not echo {echoed!r}: the option file was not read as written")
        out = load_mesh(folder / "out.obj", merge_vertices=False)
    if out.vertices.shape != vertices.shape:
        raise RuntimeError(f"MeshDenoiser changed the vertex count ({len(vertices)} -> {len(out.vertices)})")
    return np.asarray(out.vertices)


# --------------------------------------------------------------------------- registry

BASELINES: dict[str, Baseline] = {
    b.name: b
    for b in [
        Baseline(
            "bilateral", _bilateral,
            # Defaults: the values the first (3-point-per-list) grid search chose at n2 and n3.
            defaults=dict(sigma_spatial=1.0, sigma_range=0.6, normal_iterations=5, vertex_iterations=10),
            # sigma_range 2 or more weighs every neighbour alike (|n_i - n_j| <= 2): the top of the
            # grid is plain area-weighted averaging of normals.
            grid=dict(sigma_range=[0.2, 0.3, 0.45, 0.6, 0.8, 1.0, 1.3, 1.7, 2.5],
                      normal_iterations=[1, 2, 3, 5, 8, 12, 20, 30],
                      vertex_iterations=[3, 5, 10, 20, 40, 80],
                      sigma_spatial=[0.5, 1.0, 2.0, 4.0]),
            description="bilateral normal filtering (Zheng et al. 2011) + vertex update (Sun et al. 2007)",
        ),
        Baseline(
            "laplacian", _laplacian,
            defaults=dict(lamb=0.5, iterations=5, volume_constraint=False),
            # lamb 1 moves each vertex onto its neighbours' mean: the largest meaningful step.
            grid=dict(lamb=[0.03, 0.05, 0.1, 0.2, 0.3, 0.45, 0.6, 0.8, 1.0],
                      iterations=[1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 64, 128]),
            description="Laplacian smoothing, trimesh.smoothing.filter_laplacian",
        ),
        Baseline(
            "taubin", _taubin,
            defaults=dict(lamb=0.5, nu=0.53, iterations=10),
            grid=dict(lamb=[0.3, 0.5, 0.65, 0.8, 0.9, 1.0], nu=[0.3, 0.4, 0.53, 0.65, 0.8, 1.0],
                      iterations=[2, 3, 5, 7, 10, 15, 20, 30, 50, 80, 160]),
            description="Taubin lambda|mu smoothing (Taubin 1995), trimesh.smoothing.filter_taubin",
        ),
        Baseline(
            "hc", _hc,
            defaults=dict(alpha=0.1, beta=0.5, iterations=10),
            grid=dict(alpha=[0.0, 0.05, 0.1, 0.2, 0.4, 0.7, 1.0], beta=[0.2, 0.35, 0.5, 0.65, 0.8, 0.95],
                      iterations=[3, 5, 10, 20, 40, 80, 160, 320]),
            description="HC Laplacian smoothing (Vollmer et al. 1999), trimesh.smoothing.filter_humphrey",
        ),
        Baseline(
            "meshlab_two_step", _meshlab_two_step,
            # pymeshlab's own defaults (20 normal and 20 fitting steps) over-smooth: on fandisk at n2
            # they blur every crease.
            defaults=dict(smoothing_steps=1, normal_threshold=60.0, normal_steps=5, fit_steps=5),
            grid=dict(smoothing_steps=[1, 2, 3, 5, 8, 12], normal_threshold=[20.0, 40.0, 60.0, 90.0, 120.0, 150.0, 180.0],
                      normal_steps=[1, 2, 3, 5, 10, 20], fit_steps=[1, 2, 3, 5, 10, 20, 40]),
            description="two-step smoothing (Belyaev and Ohtake 2003), pymeshlab apply_coord_two_steps_smoothing",
            requires=("module", "pymeshlab"),
        ),
        Baseline(
            "sd_filter", _sd_filter,
            defaults=SD_DEFAULTS,
            grid=SD_GRID,
            description="static/dynamic filter (Zhang et al. 2015), meshsdfilter-tools MeshDenoiser",
            requires=("program", "MeshDenoiser"),
        ),
    ]
}


def get(name: str) -> Baseline:
    """The baseline registered under ``name`` (see :data:`BASELINES`)."""
    if name not in BASELINES:
        raise KeyError(f"unknown baseline {name!r}; known: {', '.join(BASELINES)}")
    return BASELINES[name]


def available() -> list[str]:
    """Names of the baselines whose dependencies are installed."""
    return [name for name, b in BASELINES.items() if b.available()]


# --------------------------------------------------------------------------- parameter search


@dataclass
class TuneResult:
    """The outcome of :func:`tune`.

    Attributes:
      baseline: its name.
      level: the noise level tuned for.
      params: the best full parameter set.
      score: its mean angular error over the training pairs (degrees).
      trials: every ``{"params", "angular_error", "seconds"}`` tried, in the order tried.
      edges: ``{parameter: "low" | "high"}`` for each searched parameter whose chosen value is the
        first or last of its grid list (lists of one value are not searched and never listed): the
        optimum may lie beyond the grid there, unless the grid end is a natural limit.
      edge_gaps: for each parameter in ``edges``, the score at the next value inside the grid minus
        the best score (degrees): a small gap means the error is flat at that end.
      rounds: coordinate-search rounds run (0 for a full grid search).
    """

    baseline: str
    level: str | float | None
    params: dict
    score: float
    trials: list = field(default_factory=list)
    edges: dict = field(default_factory=dict)
    edge_gaps: dict = field(default_factory=dict)
    rounds: int = 0


def _on_grid(baseline: Baseline, params: dict) -> dict:
    """``params`` with each searched value replaced by the nearest value of its grid list."""
    out = dict(params)
    for key, values in baseline.grid.items():
        if out.get(key) not in values:
            out[key] = min(values, key=lambda v: abs(float(v) - float(out[key])))
    return out


def _coarse_grid(baseline: Baseline, per_list: int) -> list[dict]:
    """The product of ``per_list`` values per searched list (evenly inside it), over the defaults."""
    keys = [k for k, values in baseline.grid.items() if len(values) > 1]
    picks = []
    for k in keys:
        values = baseline.grid[k]
        positions = [round((i + 1) * (len(values) - 1) / (per_list + 1)) for i in range(per_list)]
        picks.append([values[i] for i in sorted(set(positions))])
    base = {**baseline.defaults, **{k: v[len(v) // 2] for k, v in baseline.grid.items()}}
    return [{**base, **dict(zip(keys, values))} for values in itertools.product(*picks)]


def tune(
    baseline: Baseline | str,
    training_pairs: Sequence[tuple],
    level: str | float | None = None,
    grid: dict | None = None,
    search: str = "auto",
    max_rounds: int = 4,
    full_limit: int = 150,
    coarse_values: int = 3,
    starts: int = 2,
) -> TuneResult:
    """Parameter search of ``baseline`` on ``(noisy, original)`` training pairs at one noise level.

    The score is the mean over pairs of the mean angular error (degrees). ``search="full"`` scores
    every point of the product grid. ``search="coordinate"`` first scores a coarse product grid
    (``coarse_values`` values per list, evenly spaced inside it), then from each of its ``starts``
    best points sweeps one parameter at a time over its whole list, the others held at the best so
    far, until a full round changes nothing or ``max_rounds`` rounds have run, and keeps the best
    of the runs; the defaults are one more start. A diagonal polish follows (one step on two lists
    at once, until nothing improves). Every point is scored once. At
    convergence each parameter's whole list has been tried at the final point, so the result is
    optimal along every axis of the grid (a local optimum of the product grid; the coarse start
    keeps it off the ridges, such as step size x iterations, where a one-axis-at-a-time search
    from a poor start stalls). ``search="auto"`` (the default) is "full" when the product grid has
    at most ``full_limit`` points, else "coordinate". Ties keep the point found first. ``training_pairs`` must come from training meshes only (for example
    :func:`jaxdenoise.datasets.fresh_pairs` on ``synthetic/train`` at ``level``); ``level`` is only
    recorded. ``grid`` overrides ``baseline.grid``.
    """
    baseline = get(baseline) if isinstance(baseline, str) else baseline
    if not training_pairs:
        raise ValueError("tune needs at least one (noisy, original) training pair")
    if search not in ("auto", "coordinate", "full"):
        raise ValueError(f"search must be 'auto', 'coordinate' or 'full', not {search!r}")
    if grid is not None:
        baseline = Baseline(baseline.name, baseline.function, baseline.defaults, grid, baseline.description, baseline.requires)
    trials: list[dict] = []
    scores: dict[tuple, float] = {}

    def score(params: dict) -> float:
        key = tuple(sorted((k, repr(v)) for k, v in params.items()))
        if key not in scores:
            start = time.perf_counter()
            errors = [mean_angular_error(baseline(noisy, **params), original) for noisy, original in training_pairs]
            scores[key] = float(np.mean(errors))
            trials.append({"params": dict(params), "angular_error": scores[key], "seconds": time.perf_counter() - start})
        return scores[key]

    if search == "auto":
        search = "full" if int(np.prod([len(v) for v in baseline.grid.values()])) <= full_limit else "coordinate"
    rounds = 0
    if search == "full":
        for params in baseline.grid_points():
            score(params)
        best_trial = min(trials, key=lambda t: t["angular_error"])
        best, best_score = best_trial["params"], best_trial["angular_error"]
    else:
        for params in _coarse_grid(baseline, coarse_values):
            score(params)
        searched = [k for k, values in baseline.grid.items() if len(values) > 1]
        best, best_score = None, np.inf
        # Starts: the best coarse points, and the defaults (moved onto the grid where off it).
        start_points = [dict(t["params"]) for t in sorted(trials, key=lambda t: t["angular_error"])[:starts]]
        start_points.append(_on_grid(baseline, baseline.defaults))
        for start in start_points:
            point, point_score, run_rounds = start, score(start), 0
            while run_rounds < max_rounds:
                run_rounds += 1
                changed = False
                for key in searched:
                    for value in baseline.grid[key]:
                        candidate = {**point, key: value}
                        value_score = score(candidate)
                        if value_score < point_score:
                            point, point_score, changed = candidate, value_score, True
                if not changed:
                    break
            rounds = max(rounds, run_rounds)
            if point_score < best_score:
                best, best_score = point, point_score
        # Diagonal polish: one step up or down on two lists at once, until nothing improves; this
        # climbs ridges (two coupled parameters) on which one-axis moves stall.
        index = {k: {repr(v): i for i, v in enumerate(baseline.grid[k])} for k in searched}
        improved = True
        while improved:
            improved = False
            for a, b in itertools.combinations(searched, 2):
                ia, ib = index[a][repr(best[a])], index[b][repr(best[b])]
                for da, db in itertools.product((-1, 1), (-1, 1)):
                    if 0 <= ia + da < len(baseline.grid[a]) and 0 <= ib + db < len(baseline.grid[b]):
                        candidate = {**best, a: baseline.grid[a][ia + da], b: baseline.grid[b][ib + db]}
                        if score(candidate) < best_score:
                            best, best_score, improved = candidate, score(candidate), True
                            break
                if improved:
                    break
    edges, gaps = {}, {}
    for key, values in baseline.grid.items():
        if len(values) < 2 or best[key] not in (values[0], values[-1]):
            continue
        side = "low" if best[key] == values[0] else "high"
        edges[key] = side
        inner = values[1] if side == "low" else values[-2]
        gaps[key] = score({**best, key: inner}) - best_score
    return TuneResult(baseline.name, level, best, best_score, trials, edges, gaps, rounds)


def evaluate(baseline: Baseline | str, noisy, original, **params) -> dict:
    """Runs a baseline and measures it: ``angular_error``, ``vertex_distance``, ``seconds``."""
    baseline = get(baseline) if isinstance(baseline, str) else baseline
    start = time.perf_counter()
    result = baseline(noisy, **params)
    seconds = time.perf_counter() - start
    return {
        "angular_error": mean_angular_error(result, original),
        "vertex_distance": vertex_distance(result, original),
        "seconds": seconds,
    }
