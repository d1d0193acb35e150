"""Evaluation for the experiments: test cases, tuned baselines, the network, and the report.

The mean angular error (degrees, :func:`jaxdenoise.metrics.mean_angular_error`) of every test mesh
at every noise level, for: the noisy input, each baseline with parameters tuned on training
meshes only, the network's raw normals (before any vertex moves), the network followed by
the vertex update (the paper's reported number), and that result after the refinement that
``denoise`` runs by default (:mod:`jaxdenoise.refinement`, adaptive; not in the paper). Averages
per category and per level.
"""

from __future__ import annotations

import math

import json
import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
import trimesh

from jaxdenoise import baselines, metrics, mesh, noise, patches, pipeline, refinement, unet, vertex_update
from jaxdenoise.facet_graph import facet_graph
from jaxdenoise.training import TrainingMesh, cascade, examples

# A few points per baseline, around the documented grids' best values on the shared training
# meshes, so that tuning takes seconds in the CPU-sized run ("full" uses each baseline's grid).
SMALL_GRIDS = {
    "bilateral": dict(sigma_range=[0.3, 0.45], normal_iterations=[5, 15], vertex_iterations=[10]),
    "laplacian": dict(lamb=[0.3, 0.6], iterations=[1, 2, 4]),
    "taubin": dict(lamb=[0.5, 0.8], iterations=[5, 10, 20]),
    "hc": dict(beta=[0.5, 0.8], iterations=[5, 20]),
    "meshlab_two_step": dict(smoothing_steps=[1, 3], normal_steps=[5]),
    "sd_filter": dict(lam=[0.3], outer_iterations=[2]),
}

NOISY, RAW, UPDATED = "noisy", "network (raw normals)", "network + vertex update"
REFINED = "network + vertex update + refinement"
NETWORK_METHODS = (RAW, UPDATED, REFINED)
# The model shipped in the package (jaxdenoise.weights.load()), scored on the same cases.
BUNDLED_DEFAULTS, BUNDLED_PAPER = "bundled model (denoise defaults)", "bundled model (paper pipeline)"
BUNDLED_METHODS = (BUNDLED_DEFAULTS, BUNDLED_PAPER)
TITLE = "Mean angular error of the face normals (degrees, lower is better)"


@dataclass
class TestCase:
    """One noisy test mesh and its ground truth (same faces, same vertex order)."""

    name: str
    category: str | None
    level: str
    source: str  # "real" (a noisy file) or "fresh" (seeded noise)
    noisy: trimesh.Trimesh
    original: trimesh.Trimesh


def cases_from_meshes(meshes: Sequence[TrainingMesh], levels: Sequence[str], seed: int = 0,
                      kind: str = "normal") -> list[TestCase]:
    """Every mesh at every level: its real noisy file where there is one, seeded noise of ``kind``
    otherwise. Real files follow CNR's noise model, so another ``kind`` always draws fresh noise."""
    out = []
    for i, m in enumerate(meshes):
        original = trimesh.Trimesh(m.vertices, m.faces, process=False)
        for j, level in enumerate(levels):
            if level in m.noisy and kind == "normal":
                noisy, source = trimesh.Trimesh(m.noisy[level], m.faces, process=False), "real"
            else:
                noisy = noise.add_noise(original, level, kind=kind, seed=np.random.default_rng([seed, 13, i, j]))
                source = "fresh"
            out.append(TestCase(m.name, m.category, level, source, noisy, original))
    return out


def tuning_pairs(meshes: Sequence[TrainingMesh], level: str, count: int, seed: int = 0,
                 kind: str = "normal") -> list[tuple]:
    """Fresh noisy versions (noise of ``kind``) of the ``count`` smallest training meshes at ``level``."""
    chosen = sorted(meshes, key=lambda m: m.n_faces)[:count]
    out = []
    for i, m in enumerate(chosen):
        original = trimesh.Trimesh(m.vertices, m.faces, process=False)
        out.append((noise.add_noise(original, level, kind=kind, seed=np.random.default_rng([seed, 17, i])), original))
    return out


def chosen_baselines(names: Sequence[str] | None) -> list[str]:
    """``names`` that are installed (others are reported and skipped), or every available one."""
    if names is None:
        return baselines.available()
    missing = [n for n in names if not baselines.get(n).available()]
    for n in missing:
        print(f"skipping {n}: {baselines.get(n).missing}")
    return [n for n in names if n not in missing]


def tune_baselines(names: Sequence[str], meshes: Sequence[TrainingMesh], levels: Sequence[str], count: int,
                   grid: str = "small", seed: int = 0, kind: str = "normal") -> dict:
    """``{baseline: {level: {"params", "score", "seconds"}}}`` tuned on training meshes only, with
    fresh noise of ``kind``."""
    out: dict = {}
    for level in levels:
        pairs = tuning_pairs(meshes, level, count, seed, kind)
        for name in names:
            start = time.perf_counter()
            result = baselines.tune(name, pairs, level, grid=SMALL_GRIDS.get(name) if grid == "small" else None)
            out.setdefault(name, {})[level] = {
                "params": result.params, "score": result.score, "seconds": time.perf_counter() - start,
            }
    return out


def evaluate(cases: Sequence[TestCase], params, network: unet.UNetConfig, tuned: dict,
             vertex_iterations: int = 60, patch_faces: int = 60_000) -> list[dict]:
    """One row ``{"mesh", "category", "level", "source", "faces", "method", "angular_error",
    "seconds"}`` per test case and method."""
    options = pipeline.DenoiseOptions(iterations=vertex_iterations, patch_faces=patch_faces,
                                      refinement="none")  # the paper's pipeline
    refined_options = pipeline.DenoiseOptions()  # denoise's default refinement, for the last row
    rows = []
    for case in cases:
        common = {"mesh": case.name, "category": case.category, "level": case.level, "source": case.source,
                  "faces": len(case.original.faces)}
        rows.append({**common, "method": NOISY, "angular_error": metrics.mean_angular_error(case.noisy, case.original),
                     "seconds": 0.0})
        for name, per_level in tuned.items():
            start = time.perf_counter()
            result = baselines.get(name)(case.noisy, **per_level[case.level]["params"])
            rows.append({**common, "method": name, "angular_error": metrics.mean_angular_error(result, case.original),
                         "seconds": time.perf_counter() - start})
        start = time.perf_counter()
        prepared = mesh.prepare(case.noisy)
        normals = pipeline.predict_normals(prepared, params, network, options)
        raw_seconds = time.perf_counter() - start
        truth = mesh.face_normals_and_areas(np.asarray(case.original.vertices), np.asarray(case.original.faces))[0]
        rows.append({**common, "method": RAW, "angular_error": float(metrics.angular_errors_of_normals(normals, truth).mean()),
                     "seconds": raw_seconds})
        vertices = vertex_update.update_vertices(prepared.vertices, prepared.faces, normals, iterations=vertex_iterations)
        result = prepared.to_trimesh(vertices, np.asarray(case.noisy.faces))
        rows.append({**common, "method": UPDATED, "angular_error": metrics.mean_angular_error(result, case.original),
                     "seconds": time.perf_counter() - start})
        refined = prepared.to_trimesh(refinement.run(refined_options.refinement, vertices, prepared.faces),
                                      np.asarray(case.noisy.faces))
        rows.append({**common, "method": REFINED, "angular_error": metrics.mean_angular_error(refined, case.original),
                     "seconds": time.perf_counter() - start})
    return rows


def evaluate_bundled(cases: Sequence[TestCase], params, network: unet.UNetConfig, vertex_iterations: int = 60,
                     patch_faces: int = 120_000) -> list[dict]:
    """Rows like :func:`evaluate`'s for the bundled model (its own ``network`` config) through
    :func:`jaxdenoise.pipeline.denoise`: with ``denoise``'s default options, and with the paper's
    pipeline (``vertex_iterations`` vertex-update steps, no refinement), as the trained network is."""
    settings = {
        BUNDLED_DEFAULTS: pipeline.DenoiseOptions(patch_faces=patch_faces),
        BUNDLED_PAPER: pipeline.DenoiseOptions(iterations=vertex_iterations, patch_faces=patch_faces, refinement="none"),
    }
    rows = []
    for case in cases:
        common = {"mesh": case.name, "category": case.category, "level": case.level, "source": case.source,
                  "faces": len(case.original.faces)}
        for method, options in settings.items():
            start = time.perf_counter()
            result = pipeline.denoise(case.noisy, params, network, options)
            rows.append({**common, "method": method, "angular_error": metrics.mean_angular_error(result, case.original),
                         "seconds": time.perf_counter() - start})
    return rows


# Faces whose clean normal is over this many degrees from a facet-graph neighbour's are next to a
# crease, for the crease error of the research arms and of the selection set.
CREASE_DEGREES = 30.0


def crease_errors(params, network: unet.UNetConfig, meshes: Sequence[TrainingMesh],
                  crease_degrees: float = CREASE_DEGREES, first_stage=None) -> dict[str, dict]:
    """What a network does to clean meshes at their creases: ``{mesh name: {"near", "away",
    "faces", "crease_faces"}}``, the mean angle in degrees between the raw normals predicted from
    the clean mesh itself and its own normals, over the faces next to a crease (a facet-graph
    neighbour whose normal is over ``crease_degrees`` away, :func:`jaxdenoise.metrics.crease_angles`)
    and over the others. A mesh with no crease face gets NaN there. Degenerate faces are left out.
    With ``first_stage`` (``(params, network)`` of a cascade's first stage), the network sees what
    that stage makes of the clean mesh (:func:`jaxdenoise.training.cascade.first_stage`)."""
    out = {}
    for m in meshes:
        truth = mesh.face_normals_and_areas(m.vertices, m.faces)[0]
        g = facet_graph(m.faces, kind="extended")
        near = metrics.crease_angles(truth, np.asarray(g.senders), np.asarray(g.receivers)) > crease_degrees
        seen = m.vertices if first_stage is None else cascade.first_stage(m.vertices, m.faces, None, first_stage)
        clean = trimesh.Trimesh(vertices=seen, faces=m.faces, process=False)
        errors = metrics.angular_errors_of_normals(pipeline.predict_normals(mesh.prepare(clean), params, network), truth)
        defined = np.linalg.norm(truth, axis=1) > 0
        part = lambda mask: float(errors[mask].mean()) if mask.any() else float("nan")  # noqa: E731
        out[m.name] = {"near": part(near & defined), "away": part(~near & defined), "faces": m.n_faces,
                       "crease_faces": int((near & defined).sum())}
    return out


def draw_error(m: TrainingMesh, face_ids, vertices: np.ndarray) -> tuple[float, int]:
    """``(degrees, faces)``: the mean angle between the face normals of ``vertices`` (positions of
    every vertex of ``m``) and the clean mesh's, over a validation draw's faces (``face_ids``, every
    face when None) whose clean normal is defined: how far a pipeline's mesh is from the truth
    where the draw was cut."""
    ids = np.arange(m.n_faces) if face_ids is None else np.asarray(face_ids)
    _, sub_faces, vertex_ids = patches.submesh(m.vertices, m.faces, ids)
    truth = mesh.face_normals_and_areas(m.vertices, m.faces)[0][ids]
    defined = np.linalg.norm(truth, axis=1) > 0
    normals = mesh.face_normals_and_areas(np.asarray(vertices)[vertex_ids], sub_faces)[0]
    return float(metrics.angular_errors_of_normals(normals, truth)[defined].mean()), int(len(ids))


def errors_after_stages(meshes: Sequence[TrainingMesh], config, stages: Sequence) -> list[dict]:
    """Per validation draw of ``meshes`` (:func:`jaxdenoise.training.examples.validation_draws` of
    the training config ``config``): ``{"mesh", "level", "faces", "values"}``, ``values[k]`` the
    draw's :func:`draw_error` after ``stages[0]`` to ``stages[k]`` in turn, each a ``(params,
    network)`` pair with its vertex update (:func:`jaxdenoise.training.cascade.first_stage`). One
    chain per draw, so scoring K passes of a model costs K stages, not K(K+1)/2."""
    out = []
    for m, level, vertices, face_ids, _ in examples.validation_draws(meshes, config):
        values, faces = [], 0
        for stage in stages:
            vertices = cascade.first_stage(vertices, m.faces, face_ids, stage)
            value, faces = draw_error(m, face_ids, vertices)
            values.append(value)
        out.append({"mesh": m.name, "level": level, "faces": faces, "values": values})
    return out


def crease_part_values(creases: dict, key: str) -> list[float]:
    """The meshes' errors in part ``key`` (``"near"`` or ``"away"``) of :func:`crease_errors`; a
    mesh with no face next to a crease (NaN there) has no say in that part."""
    return [e[key] for e in creases.values() if not math.isnan(e[key])]


def methods_of(rows: Sequence[dict]) -> list[str]:
    seen = []
    for r in rows:
        if r["method"] not in seen:
            seen.append(r["method"])
    return seen


def summarise(rows: Sequence[dict], metric: str = "angular_error") -> dict:
    """``{"by_category": {cat: {method: mean}}, "by_level": {...}, "overall": {method: mean}}`` of
    the rows' ``metric``."""
    def means(key):
        groups: dict = {}
        for r in rows:
            groups.setdefault(r[key] if key else "all", {}).setdefault(r["method"], []).append(r[metric])
        return {g: {m: float(np.mean(v)) for m, v in per.items()} for g, per in groups.items()}

    return {"by_category": means("category"), "by_level": means("level"), "overall": means(None)["all"]}


def markdown_table(rows: Sequence[dict], summary: dict, metric: str = "angular_error", scale: float = 1.0) -> str:
    """The rows' ``metric`` (mean angular error in degrees by default) per test case, then averages
    per category and level (``summary`` of the same metric), every number times ``scale``."""
    methods = methods_of(rows)
    lines = ["| mesh | category | level | faces | " + " | ".join(methods) + " |",
             "|---|---|---|---:|" + "---:|" * len(methods)]
    cases: dict = {}
    for r in rows:
        key = (r["mesh"], r["level"])
        cases.setdefault(key, {"category": r["category"], "faces": r["faces"], "source": r["source"]})[r["method"]] = r[metric]
    for (name, level), c in cases.items():
        label = f"{level} (file)" if c["source"] == "real" else level
        lines.append(f"| {name} | {c['category']} | {label} | {c['faces']} | "
                     + " | ".join(f"{scale * c.get(m, float('nan')):.2f}" for m in methods) + " |")
    for title, groups in (("category", summary["by_category"]), ("level", summary["by_level"])):
        for group, per in groups.items():
            lines.append(f"| **mean, {title} {group}** | | | | "
                         + " | ".join(f"{scale * per.get(m, float('nan')):.2f}" for m in methods) + " |")
    lines.append("| **mean, all** | | | | " + " | ".join(f"{scale * summary['overall'][m]:.2f}" for m in methods) + " |")
    return "\n".join(lines) + "\n"


def svg_plot(summary: dict, title: str = "Mean angular error (degrees) by noise level") -> str:
    """A grouped bar chart (plain SVG, no plotting library): levels and overall on x, one bar per method."""
    groups = list(summary["by_level"].items()) + [("all", summary["overall"])]
    methods = list(summary["overall"])
    colours = ["#999999", "#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#d62728", "#17becf"]
    top = max(max(per.values()) for _, per in groups) * 1.1 or 1.0
    height, left, bottom, bar, gap = 360, 50, 300, 14, 25
    # The axis ends where the last group of bars does; the legend is as wide as its longest label
    # (about 6.5 px a character at font-size 11).
    width = left + 15 + len(groups) * (len(methods) * (bar + 2) + gap)
    legend = 35 + int(6.5 * max(len(str(m)) for m in methods))
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width + legend}" height="{height}" font-family="sans-serif" font-size="11">',
           f'<text x="{left}" y="20" font-size="14">{title}</text>',
           f'<line x1="{left}" y1="{bottom}" x2="{width}" y2="{bottom}" stroke="black"/>',
           f'<line x1="{left}" y1="40" x2="{left}" y2="{bottom}" stroke="black"/>']
    for t in np.linspace(0, top, 5):
        y = bottom - (bottom - 40) * t / top
        out.append(f'<text x="{left - 5}" y="{y + 4:.1f}" text-anchor="end">{t:.1f}</text>')
    x = left + 15
    for name, per in groups:
        start = x
        for i, m in enumerate(methods):
            h = (bottom - 40) * per.get(m, 0.0) / top
            out.append(f'<rect x="{x}" y="{bottom - h:.1f}" width="{bar}" height="{h:.1f}" fill="{colours[i % len(colours)]}"/>')
            x += bar + 2
        out.append(f'<text x="{(start + x) / 2:.1f}" y="{bottom + 15}" text-anchor="middle">{name}</text>')
        x += gap
    for i, m in enumerate(methods):
        y = 50 + 16 * i
        out.append(f'<rect x="{width + 10}" y="{y - 9}" width="10" height="10" fill="{colours[i % len(colours)]}"/>')
        out.append(f'<text x="{width + 25}" y="{y}">{m}</text>')
    out.append("</svg>")
    return "\n".join(out) + "\n"


def scaled_summary(summary: dict, scale: float) -> dict:
    """``summary`` with every mean times ``scale`` (to plot small quantities in readable units)."""
    return {
        "by_category": {g: {m: v * scale for m, v in per.items()} for g, per in summary["by_category"].items()},
        "by_level": {g: {m: v * scale for m, v in per.items()} for g, per in summary["by_level"].items()},
        "overall": {m: v * scale for m, v in summary["overall"].items()},
    }


def svg_stack(panels: Sequence[str]) -> str:
    """One SVG of :func:`svg_plot` panels stacked top to bottom (each nested at its offset)."""
    sizes = [tuple(float(v) for v in re.search(r'width="([\d.]+)" height="([\d.]+)"', p).groups()) for p in panels]
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{max(w for w, _ in sizes):g}" '
           f'height="{sum(h for _, h in sizes):g}">']
    y = 0.0
    for panel, (_, h) in zip(panels, sizes):
        out.append(panel.replace("<svg ", f'<svg y="{y:g}" ', 1).rstrip("\n"))
        y += h
    out.append("</svg>")
    return "\n".join(out) + "\n"


def write_report(workdir: str | Path, rows: Sequence[dict], summary: dict, meta: dict, notes: str = "") -> dict:
    """Writes ``results.json``, ``results.md`` (the per-method table, ``notes``, then every test
    case) and ``results.svg`` to ``workdir``; returns their paths."""
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    paths = {"json": workdir / "results.json", "markdown": workdir / "results.md", "plot": workdir / "results.svg"}
    paths["json"].write_text(json.dumps({**meta, "summary": summary, "rows": list(rows)}, indent=2, default=jsonable) + "\n")
    cases = len({(r["mesh"], r["level"]) for r in rows})
    paths["markdown"].write_text(f"# {TITLE}\n\n" + method_table(summary, "Per method", cases)
                                 + (f"\n{notes}\n" if notes else "")
                                 + "\n## Per test case (degrees)\n\n" + markdown_table(rows, summary))
    paths["plot"].write_text(svg_plot(summary))
    return paths


def jsonable(value):
    """``json.dumps``' ``default``: numpy scalars and arrays as Python numbers and lists."""
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def bars_table(rows: Sequence[dict]) -> list[str]:
    """The Markdown table of the ``bar_*`` rows of a quality results file (``bench_quality``):
    each bar, the model's value, the bar and whether it is met (also the model card's table)."""
    lines = ["| bar | level | model | bar | best baseline | met |", "|---|---|---|---|---|---|"]
    for r in rows:
        if r["metric"].startswith("bar_"):
            lines.append(f"| {r['metric'][4:]} {r['mesh']} | {r['level']} | {r['value']:.2f} | {r['bar']:.2f} | "
                         f"{r.get('best_baseline', 'paper')} | {'yes' if r['met'] else 'no'} |")
    return lines


def stage_history(stage: dict, root: str | Path = Path(__file__).resolve().parent.parent) -> list[dict]:
    """The logged entries of one stage of a ``stages.json`` (its ``history`` file, relative to
    the repository ``root`` or absolute)."""
    payload = json.loads((Path(root) / stage["history"]).read_text())
    return payload["history"] if isinstance(payload, dict) else payload


def method_table(summary: dict, title: str = TITLE, cases: int | None = None) -> str:
    """``summary`` as one line per method and one column per category, noise level and overall
    mean, under ``title`` (units in it), padded so it reads in a terminal and as Markdown."""
    columns = ([("category", g) for g in summary["by_category"]] + [("level", g) for g in summary["by_level"]]
               + [("all", "all")])
    header = ["method"] + [str(g) for _, g in columns]

    def value(method, kind, group):
        per = summary["overall"] if kind == "all" else summary["by_" + kind][group]
        return f"{per[method]:.2f}" if method in per else "-"

    body = [[m] + [value(m, kind, g) for kind, g in columns] for m in summary["overall"]]
    widths = [max(len(line[i]) for line in [header] + body) for i in range(len(header))]

    def line(cells):
        return "| " + " | ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(cells, widths))) + " |"

    rule = "|" + "|".join("-" * (w + 1) + ("-" if i == 0 else ":") for i, w in enumerate(widths)) + "|"
    count = f" {cases}" if cases is not None else ""
    kinds = (f"columns: means per category ({', '.join(map(str, summary['by_category']))}), per noise level "
             f"({', '.join(summary['by_level'])}) and over all{count} test cases")
    return "\n".join([f"{title}; {kinds}", "", line(header), rule] + [line(b) for b in body]) + "\n"


def _where(summary: dict, method: str, reference: str) -> str:
    """The categories and levels whose mean for ``method`` is below ``reference``'s, in words."""
    parts = []
    for kind in ("category", "level"):
        better = [str(g) for g, per in summary["by_" + kind].items()
                  if method in per and reference in per and per[method] < per[reference]]
        if better:
            parts.append(f"{'categories' if kind == 'category' and len(better) > 1 else kind} {', '.join(better)}")
    return "; ".join(parts) if parts else "on no category or level mean"


def comparison(rows: Sequence[dict], summary: dict, train_steps: int, train_seconds: float,
               bundled_steps: int | None = None) -> str:
    """Two or three plain sentences on what the table means, computed from ``rows``: how long the
    network here trained against the shipped model, and where each beats the best tuned baseline."""
    methods = methods_of(rows)
    baseline = [m for m in methods if m not in (NOISY, *NETWORK_METHODS, *BUNDLED_METHODS)]
    trained = [m for m in NETWORK_METHODS if m in methods]
    bundled = [m for m in BUNDLED_METHODS if m in methods]
    overall = summary["overall"]
    shipped = f"the bundled model was trained for {bundled_steps:,} steps" if bundled_steps else "the bundled model is the one shipped in the package"
    text = [f"The network trained here ran {train_steps:,} steps ({train_seconds / 60:.1f} minutes on this machine, "
            f"with its data preparation and compiles); {shipped}."]
    if not baseline or not trained:
        return " ".join(text)
    reference = min(baseline, key=overall.get)
    best = {"trained network": min(trained, key=overall.get)}
    if bundled:
        best["bundled model"] = min(bundled, key=overall.get)
    text.append(f"Over all test cases, tuned {reference} (the best baseline) scores {overall[reference]:.2f} degrees, "
                + " and ".join(f"the {who} {overall[m]:.2f} in its best row, \"{m}\"" for who, m in best.items()) + ".")
    per_case: dict = {}
    for r in rows:
        per_case.setdefault((r["mesh"], r["level"]), {})[r["method"]] = r["angular_error"]
    wins = []
    for who, m in best.items():
        count = sum(1 for c in per_case.values() if m in c and reference in c and c[m] < c[reference])
        wins.append(f"the {who} beats tuned {reference} on {count} of {len(per_case)} cases ({_where(summary, m, reference)})")
    text.append(wins[0][0].upper() + "; ".join(wins)[1:] + ".")
    return " ".join(text)


RESULTS = Path(__file__).resolve().parent.parent / "benchmarks" / "results"


def _rows(name: str) -> list[dict]:
    path = RESULTS / name
    return json.loads(path.read_text())["rows"] if path.is_file() else []


def _rate(rows: Sequence[dict], faces: float) -> float | None:
    """Seconds at ``faces`` from measured ``(faces, seconds)`` rows: linear between them,
    proportional to the faces beyond the largest, the smallest's value below it."""
    points = sorted((r["faces"], r["value"]) for r in rows)
    if not points:
        return None
    xs, ys = zip(*points)
    if faces > xs[-1]:
        return ys[-1] * faces / xs[-1]
    return float(np.interp(faces, xs, ys))


def estimate_seconds(config, train_faces: Sequence[int], test_faces: Sequence[int], baseline_names: Sequence[str]) -> dict | None:
    """An estimate (not a measurement) of the main job's seconds on this machine, from the rates
    measured in ``benchmarks/results`` (read as data): ``{"train", "evaluate", "total"}``, or None
    where those files are missing. Training: ``train.json``'s warm step plus example preparation
    at the patch size, per step, plus two compiles; evaluation: ``core.json``'s warm ``denoise``
    per face for three network passes per case (the trained one, the bundled one twice) plus a
    compile per test mesh and network, and ``baselines.json``'s seconds per face for each
    baseline on every case and every tuning point."""
    train = config.train
    measured = _rows("train.json")
    if not measured:
        return None
    sampled = min({r["sampled_faces"] for r in measured}, key=lambda s: abs(s - train.sampled_faces))
    at = [r for r in measured if r["sampled_faces"] == sampled]
    faces = float(np.mean([min(f, train.patch_faces) for f in train_faces])) if train_faces else train.patch_faces
    per_step = sum(_rate([r for r in at if r["metric"] == m], faces) or 0.0 for m in ("train_step_warm", "example_preparation"))
    first = _rate([r for r in at if r["metric"] == "train_step_first"], faces) or 0.0
    train_seconds = train.steps * per_step + 2 * first

    core = _rows("core.json")
    warm = [r for r in core if r["metric"] == "denoise_warm" and r.get("patch_faces") == 120_000]
    compile_rows = [r for r in core if r["metric"] == "forward_first_call"]
    cases = [f for f in test_faces for _ in config.test_levels]
    evaluate = sum(3 * (_rate(warm, f) or 0.0) for f in cases)
    evaluate += 2 * sum(_rate(compile_rows, f) or 0.0 for f in test_faces)
    timed = [r for r in _rows("baselines.json") if r["metric"] == "seconds"]
    smallest = sorted(train_faces)[:config.tune_meshes] or [0]
    for name in baseline_names:
        per_face = [r["value"] / r["faces"] for r in timed if r["baseline"] == name]
        if not per_face:
            continue
        rate = float(np.median(per_face))
        grid = SMALL_GRIDS.get(name) if config.tune_grid == "small" else None
        grid = grid if grid is not None else baselines.get(name).grid
        points = min(int(np.prod([len(v) for v in grid.values()])) if grid else 1, 150)
        evaluate += rate * (sum(cases) + points * len(config.test_levels) * sum(smallest))
    return {"train": train_seconds, "evaluate": evaluate, "total": train_seconds + evaluate}
