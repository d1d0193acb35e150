"""The learning curve of a lineage of training stages, from their committed histories.

    python -m benchmarks.bench_learning_curve [--stages experiments/checkpoints/he_init/stages.json]

Each stage of a ``stages.json`` (the file behind the bundled model's card) starts from the
parameters of the one before and names its history. Their steps are laid end to end, and the
benchmark writes, by cumulative step, the validation error (mean angle of the raw normals on the
held-back training meshes, degrees; every stage of a lineage validates on the same meshes and
draws) and the mean training loss over windows of ``--window`` steps, to
``benchmarks/results/learning_curve.json`` and a line plot ``learning_curve.svg``. No timing:
the numbers are read, not measured.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from benchmarks.common import REPO, RESULTS, write_results

DEFAULT_STAGES = REPO / "experiments" / "checkpoints" / "he_init" / "stages.json"


def stage_history(stage: dict) -> list[dict]:
    """The logged entries of one stage of a ``stages.json`` (its history file, relative to the
    repository or absolute)."""
    payload = json.loads((REPO / stage["history"]).read_text())
    return payload["history"] if isinstance(payload, dict) else payload


def stage_rows(stages: list[dict], window: int) -> list[dict]:
    """Validation and windowed training-loss rows of ``stages`` on one cumulative step axis."""
    rows, offset = [], 0
    for stage in stages:
        history = stage_history(stage)
        common = {"stage": stage["config"], "mesh": "validation meshes", "faces": None}
        for entry in history:
            if "validation" in entry:
                rows.append({"metric": "validation", "value": entry["validation"], "unit": "deg",
                             "step": offset + entry["step"], **common})
        losses = np.array([entry["loss"] for entry in history])
        for start in range(0, len(losses) - window + 1, window):
            rows.append({"metric": f"train_loss_mean_{window}", "value": float(losses[start:start + window].mean()),
                         "unit": "deg", "step": offset + start + window, **common})
        offset += len(history)
    return rows


def svg_lines(rows: list[dict], window: int) -> str:
    """Two polylines, validation and windowed training loss, against the cumulative step."""
    series = {"validation": "#d62728", f"train_loss_mean_{window}": "#1f77b4"}
    points = {m: [(r["step"], r["value"]) for r in rows if r["metric"] == m] for m in series}
    steps = [s for p in points.values() for s, _ in p]
    values = [v for p in points.values() for _, v in p]
    low, high = np.floor(min(values)), np.ceil(max(values))
    width, height, left, bottom, top = 640, 340, 50, 290, 40
    x = lambda s: left + (width - left - 20) * s / max(steps)  # noqa: E731
    y = lambda v: bottom - (bottom - top) * (v - low) / max(high - low, 1e-9)  # noqa: E731
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width + 200}" height="{height}" font-family="sans-serif" font-size="11">',
           f'<text x="{left}" y="20" font-size="14">Learning curve (degrees) by cumulative step</text>',
           f'<line x1="{left}" y1="{bottom}" x2="{width}" y2="{bottom}" stroke="black"/>',
           f'<line x1="{left}" y1="{top}" x2="{left}" y2="{bottom}" stroke="black"/>']
    for v in np.linspace(low, high, 5):
        out.append(f'<text x="{left - 5}" y="{y(v) + 4:.1f}" text-anchor="end">{v:.1f}</text>')
    for s in np.linspace(0, max(steps), 5):
        out.append(f'<text x="{x(s):.1f}" y="{bottom + 15}" text-anchor="middle">{s:.0f}</text>')
    for stage in dict.fromkeys(r["stage"] for r in rows):
        last = max(r["step"] for r in rows if r["stage"] == stage)
        out.append(f'<line x1="{x(last):.1f}" y1="{top}" x2="{x(last):.1f}" y2="{bottom}" stroke="#cccccc"/>')
        out.append(f'<text x="{x(last) - 3:.1f}" y="{top + 10}" text-anchor="end" fill="#777777">{stage}</text>')
    for i, (metric, colour) in enumerate(series.items()):
        path = " ".join(f"{x(s):.1f},{y(v):.1f}" for s, v in points[metric])
        out.append(f'<polyline points="{path}" fill="none" stroke="{colour}" stroke-width="1.5"/>')
        out.append(f'<rect x="{width + 10}" y="{50 + 16 * i - 9}" width="10" height="10" fill="{colour}"/>')
        out.append(f'<text x="{width + 25}" y="{50 + 16 * i}">{metric}</text>')
    out.append("</svg>")
    return "\n".join(out) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--stages", type=Path, default=DEFAULT_STAGES)
    parser.add_argument("--window", type=int, default=250, help="training steps per loss average")
    args = parser.parse_args(argv)
    if args.window < 1:
        parser.error(f"--window must be at least 1 step, got {args.window}")
    stages = json.loads(args.stages.read_text())["stages"]
    rows = stage_rows(stages, args.window)
    if not any(r["metric"] == "validation" for r in rows):
        parser.error(f"the histories of {args.stages} hold no validation entry: nothing to plot")
    for row in rows:
        if row["metric"] == "validation":
            print(f"step {row['step']:6d}  {row['stage']:10s}  validation {row['value']:.2f} deg")
    (RESULTS / "learning_curve.svg").write_text(svg_lines(rows, args.window))
    print(f"wrote {write_results('learning_curve', rows, {'stages': str(args.stages)})}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
