"""The toy case of paper figure 7: a wide bump on a flat square, flattened by vertex updating.

Run from the repository root: ``python -m benchmarks.bench_multiscale_toy``. Writes
``benchmarks/results/multiscale_toy.json`` and ``benchmarks/results/multiscale_toy.svg``.

The mesh is a square grid of side 1 in z = 0 (``N x N`` vertices, two triangles per cell) with a
Gaussian bump spanning many faces. Every estimated normal is +z, at every level, so the exact
answer is a plane; with normals fixed to +z a step only moves vertices in z, and the remaining
spread of z measures how far from flat the result still is. Single-scale updating (eq. 6)
diffuses the bump one vertex ring per step; multi-scale updating (eq. 9-10) first pulls vertices
towards the barycentres of coarse Graclus clusters (:func:`jaxdenoise.coarsening.mesh_hierarchy`
on the toy mesh itself, as the pipeline would build it), a wider neighbourhood.

For each budget of total iterations, the multi-scale schedules are the paper's proportions
(80, 20, 20) scaled to the budget, and (budget - 20, 10, 10) as in figure 7 (c, d).
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

from benchmarks.common import RESULTS, write_results
from jaxdenoise import coarsening, vertex_update

N = 81  # vertices per side: 12,800 faces
AMPLITUDE = 0.25
WIDTH = 0.12  # standard deviation of the bump, in units of the side (about 10 cells)
BUDGETS = (20, 40, 80, 120, 160, 320, 640, 1000, 2000)
FIGURE_7 = {"single_scale": (160, 2000), "multi_scale": ((100, 10, 10), (500, 10, 10), (80, 20, 20))}
MESH = f"toy_bump_{N}x{N}"


def toy_mesh(n: int = N) -> tuple[np.ndarray, np.ndarray]:
    """``(vertices [n*n, 3], faces [2 (n-1)^2, 3])``: the bumped square, vertex ``i * n + j`` at
    ``(i, j) / (n - 1)``, counter-clockwise seen from +z."""
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    x, y = i.ravel() / (n - 1), j.ravel() / (n - 1)
    z = AMPLITUDE * np.exp(-((x - 0.5) ** 2 + (y - 0.5) ** 2) / (2 * WIDTH**2))
    a, b = (t.ravel() for t in np.meshgrid(np.arange(n - 1), np.arange(n - 1), indexing="ij"))
    v00, v10, v01, v11 = a * n + b, (a + 1) * n + b, a * n + b + 1, (a + 1) * n + b + 1
    faces = np.concatenate([np.stack([v00, v10, v11], 1), np.stack([v00, v11, v01], 1)])
    return np.stack([x, y, z], axis=1), faces.astype(np.int64)


def schedules(budget: int) -> dict[str, tuple[int, int, int]]:
    """Multi-scale iterations (coarsest first) with ``budget`` steps in all."""
    fine = max(1, round(budget / 6))
    out = {"multi_scale_4:1:1": (budget - 2 * fine, fine, fine)}
    if budget > 20:
        out["multi_scale_fine_10"] = (budget - 20, 10, 10)
    return out


def flatness(vertices: np.ndarray) -> dict[str, float]:
    z = vertices[:, 2]
    return {"z_std": float(z.std()), "z_max_deviation": float(np.abs(z - z.mean()).max()), "z_mean": float(z.mean())}


def main(argv=None) -> int:
    argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter).parse_args(argv)
    vertices, faces = toy_mesh()
    n_face = int(faces.shape[0])
    start = time.perf_counter()
    h = coarsening.mesh_hierarchy(vertices, faces)
    hierarchy_s = time.perf_counter() - start
    up = [np.tile([0.0, 0.0, 1.0], (size, 1)) for size in h.sizes]
    initial = flatness(vertices)
    rows = []

    def run(method, iterations):
        start = time.perf_counter()
        if method == "single_scale":
            out = vertex_update.update_vertices(vertices, faces, up[0], iterations=iterations)
            total = int(iterations)
        else:
            out = vertex_update.multiscale_update(vertices, faces, up, h.clusters, iterations=iterations)
            total = int(sum(iterations))
        seconds = time.perf_counter() - start  # includes the compile of each new length
        values = flatness(out)
        listed = list(iterations) if isinstance(iterations, tuple) else [int(iterations)]
        for metric in ("z_std", "z_max_deviation"):
            rows.append({"metric": metric, "value": round(values[metric], 7), "unit": "side", "mesh": MESH,
                         "faces": n_face, "method": method, "iterations": listed, "total_iterations": total,
                         "relative_to_start": round(values[metric] / initial[metric], 6)})
        print(f"{method:22s} {str(listed):18s} {total:5d}  z_std {values['z_std']:.6f}"
              f"  max|z-mean| {values['z_max_deviation']:.6f}  mean z {values['z_mean']:.5f}  {seconds:.2f} s",
              flush=True)
        return out

    for metric in ("z_std", "z_max_deviation"):
        rows.append({"metric": metric, "value": round(initial[metric], 7), "unit": "side", "mesh": MESH,
                     "faces": n_face, "method": "start", "iterations": [0], "total_iterations": 0,
                     "relative_to_start": 1.0})
    for budget in BUDGETS:
        run("single_scale", budget)
        for method, iterations in schedules(budget).items():
            run(method, iterations)
    sections = {"start": vertices}
    for iterations in FIGURE_7["single_scale"]:
        sections[f"single scale {iterations}"] = run("single_scale", iterations)
    for iterations in FIGURE_7["multi_scale"]:
        out = run("multi_scale_figure_7", iterations)
        if iterations != (80, 20, 20):
            sections[f"multi-scale {iterations}"] = out

    extra = {"toy": {"grid_vertices_per_side": N, "amplitude": AMPLITUDE, "bump_std": WIDTH,
                     "hierarchy_sizes": h.sizes, "hierarchy_seconds": round(hierarchy_s, 3),
                     "normals": "+z at every level"}}
    path = write_results("multiscale_toy", rows, extra)
    svg = RESULTS / "multiscale_toy.svg"
    svg.write_text(figure(rows, sections, vertices))
    print(f"wrote {path} and {svg}")
    return 0


# --------------------------------------------------------------------------- the picture

COLOURS = {"single_scale": "#d62728", "multi_scale_4:1:1": "#1f77b4", "multi_scale_fine_10": "#2ca02c"}
SECTION_COLOURS = ["#7f7f7f", "#ff9896", "#d62728", "#9ecae1", "#1f77b4"]


def _polyline(points, colour, width=1.8, dash=None):
    path = " ".join(f"{x:.1f},{y:.1f}" for x, y in points)
    dashes = f' stroke-dasharray="{dash}"' if dash else ""
    return f'<polyline points="{path}" fill="none" stroke="{colour}" stroke-width="{width}"{dashes}/>'


def _text(x, y, s, size=11, anchor="middle", extra=""):
    return f'<text x="{x:.1f}" y="{y:.1f}" font-size="{size}" text-anchor="{anchor}" {extra}>{s}</text>'


def figure(rows, sections, vertices) -> str:
    """Two panels: z spread against total iterations (log-log), and the middle cross-section."""
    width, height = 980, 420
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
           f'font-family="sans-serif" viewBox="0 0 {width} {height}">',
           '<rect width="100%" height="100%" fill="white"/>']

    # Left: z_std / z_std at start, log-log.
    left, top, w, h = 70, 40, 380, 310
    x_lo, x_hi = math.log10(10), math.log10(3000)
    ratios = [r["relative_to_start"] for r in rows if r["metric"] == "z_std" and r["total_iterations"] > 0]
    y_lo, y_hi = math.floor(math.log10(min(ratios))), 0.0
    sx = lambda v: left + (math.log10(v) - x_lo) / (x_hi - x_lo) * w  # noqa: E731
    sy = lambda v: top + (y_hi - math.log10(v)) / (y_hi - y_lo) * h  # noqa: E731
    out.append(f'<rect x="{left}" y="{top}" width="{w}" height="{h}" fill="none" stroke="black"/>')
    for e in range(1, 4):
        for m in (1, 2, 5):
            v = m * 10**e
            if 10 <= v <= 3000:
                out.append(f'<line x1="{sx(v):.1f}" y1="{top}" x2="{sx(v):.1f}" y2="{top + h}" stroke="#eee"/>')
                out.append(_text(sx(v), top + h + 15, str(v), 10))
    for e in range(int(y_lo), 1):
        v = 10.0**e
        out.append(f'<line x1="{left}" y1="{sy(v):.1f}" x2="{left + w}" y2="{sy(v):.1f}" stroke="#eee"/>')
        out.append(_text(left - 6, sy(v) + 4, f"1e{e}", 10, "end"))
    out.append(_text(left + w / 2, top + h + 34, "total vertex-update iterations (log)", 12))
    out.append(_text(18, top + h / 2, "z std / z std at start (log)", 12, extra=f'transform="rotate(-90 18 {top + h / 2})"'))
    out.append(_text(left + w / 2, 24, f"Flattening the bump ({MESH}, normals +z)", 13, extra='font-weight="bold"'))
    for i, (method, colour) in enumerate(COLOURS.items()):
        pts = sorted((r["total_iterations"], r["relative_to_start"]) for r in rows
                     if r["metric"] == "z_std" and r["method"] == method)
        out.append(_polyline([(sx(x), sy(y)) for x, y in pts], colour))
        out.extend(f'<circle cx="{sx(x):.1f}" cy="{sy(y):.1f}" r="2.5" fill="{colour}"/>' for x, y in pts)
        label = {"single_scale": "single scale (eq. 6)", "multi_scale_4:1:1": "multi-scale, (4:1:1) of budget",
                 "multi_scale_fine_10": "multi-scale, (budget-20, 10, 10)"}[method]
        out.append(_polyline([(left + 12, top + h - 50 + 16 * i), (left + 36, top + h - 50 + 16 * i)], colour))
        out.append(_text(left + 42, top + h - 46 + 16 * i, label, 11, "start"))

    # Right: z along the middle row of the grid, y = 0.5.
    left2 = 560
    row = np.abs(vertices[:, 1] - 0.5) < 1e-9
    order = np.argsort(vertices[row, 0])
    z_hi = AMPLITUDE * 1.05
    z_lo = min(float(v[row, 2].min()) for v in sections.values()) - 0.01
    px = lambda v: left2 + v * w  # noqa: E731
    pz = lambda v: top + (z_hi - v) / (z_hi - z_lo) * h  # noqa: E731
    out.append(f'<rect x="{left2}" y="{top}" width="{w}" height="{h}" fill="none" stroke="black"/>')
    for v in (0.0, 0.25, 0.5, 0.75, 1.0):
        out.append(_text(px(v), top + h + 15, f"{v:g}", 10))
    for v in np.arange(0.0, z_hi, 0.05):
        out.append(f'<line x1="{left2}" y1="{pz(v):.1f}" x2="{left2 + w}" y2="{pz(v):.1f}" stroke="#eee"/>')
        out.append(_text(left2 - 6, pz(v) + 4, f"{v:.2f}", 10, "end"))
    out.append(_text(left2 + w / 2, top + h + 34, "x (side = 1), cross-section at y = 0.5", 12))
    out.append(_text(left2 + w / 2, 24, "Cross-sections (figure 7's iteration counts)", 13, extra='font-weight="bold"'))
    for i, ((label, v), colour) in enumerate(zip(sections.items(), SECTION_COLOURS)):
        xs, zs = v[row, 0][order], v[row, 2][order]
        dash = "5,3" if label == "start" else None
        out.append(_polyline([(px(x), pz(z)) for x, z in zip(xs, zs)], colour, dash=dash))
        out.append(_polyline([(left2 + 12, top + 16 + 16 * i), (left2 + 36, top + 16 + 16 * i)], colour, dash=dash))
        out.append(_text(left2 + 42, top + 20 + 16 * i, label, 11, "start"))
    out.append("</svg>")
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    sys.exit(main())
