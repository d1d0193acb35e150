"""Evaluation for the experiments: test cases, tuned baselines, the network, and the report.

The mean angular error (degrees, :func:`jaxdenoise.metrics.mean_angular_error`) of every test mesh
at every noise level, for: the noisy input, each baseline with parameters tuned on training
meshes only, the network's raw normals (before any vertex moves), the network followed by
the vertex update (the paper's reported number), and that result after the refinement that
``denoise`` runs by default (:mod:`jaxdenoise.refinement`, adaptive; not in the paper). Averages
per category and per level.
"""

from __future__ import annotations

import json
import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
import trimesh

from jaxdenoise import baselines, metrics, mesh, noise, pipeline, refinement, unet, vertex_update
from jaxdenoise.training import TrainingMesh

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


def write_report(workdir: str | Path, rows: Sequence[dict], summary: dict, meta: dict) -> dict:
    """Writes ``results.json``, ``results.md`` and ``results.svg`` to ``workdir``; returns their paths."""
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    paths = {"json": workdir / "results.json", "markdown": workdir / "results.md", "plot": workdir / "results.svg"}
    paths["json"].write_text(json.dumps({**meta, "summary": summary, "rows": list(rows)}, indent=2, default=jsonable) + "\n")
    paths["markdown"].write_text("# Mean angular error (degrees)\n\n" + markdown_table(rows, summary))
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
