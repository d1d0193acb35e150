"""Two training runs side by side, step by step, where they saw the same examples.

    python -m benchmarks.compare_runs RUN BASELINE --name NAME [--window 250]

RUN and BASELINE are checkpoints or history files (``{"history": [...]}``, as in
``experiments/checkpoints/shipped/``). Runs with the same seed and data draw the same example
(mesh, level, noise, patch) at every step whatever their network, so the difference of their
losses step by step is a paired comparison, far less noisy than comparing two means. Only steps
where both saw the same mesh and level count. Validations are listed as logged. Where the runs'
losses measure different things (one samples its loss faces otherwise), only validations
compare; say so with ``--note``.

Writes ``benchmarks/results/NAME.json``: one row per window of steps (mean loss of each run and
the mean paired difference with its standard error), and one per validation.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from flax import serialization

from benchmarks.common import result_name, write_results
from jaxdenoise import train


def history_of(path: Path) -> list[dict]:
    if path.suffix == ".json":
        return json.loads(path.read_text())["history"]
    return train.saved_run(serialization.msgpack_restore(path.read_bytes())).history


def paired_windows(run: list[dict], base: list[dict], window: int) -> list[dict]:
    n = min(len(run), len(base))
    same = np.array([run[i]["mesh"] == base[i]["mesh"] and run[i]["level"] == base[i]["level"] for i in range(n)])
    diff = np.array([run[i]["loss"] - base[i]["loss"] for i in range(n)])
    rows = []
    for lo in range(0, n, window):
        keep = np.flatnonzero(same[lo:lo + window]) + lo
        if keep.size < 2:
            continue
        d = diff[keep]
        rows.append({"first_step": lo + 1, "last_step": min(n, lo + window), "paired_steps": int(keep.size),
                     "run_loss": float(np.mean([run[i]["loss"] for i in keep])),
                     "baseline_loss": float(np.mean([base[i]["loss"] for i in keep])),
                     "paired_difference": float(d.mean()), "standard_error": float(d.std(ddof=1) / np.sqrt(d.size))})
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path)
    parser.add_argument("baseline", type=Path)
    parser.add_argument("--name", type=result_name, required=True)
    parser.add_argument("--window", type=int, default=250)
    parser.add_argument("--note", default="", help="what the reader must know, kept in the result file")
    args = parser.parse_args(argv)
    run, base = history_of(args.run), history_of(args.baseline)
    rows = []
    for w in paired_windows(run, base, args.window):
        rows.append({"metric": "training_loss_paired_difference", "value": w["paired_difference"], "unit": "deg",
                     "mesh": "training stream", "faces": None, **w})
        print(f"steps {w['first_step']:5d}-{w['last_step']:5d}: run {w['run_loss']:.3f}  baseline "
              f"{w['baseline_loss']:.3f}  difference {w['paired_difference']:+.3f} +- {w['standard_error']:.3f} deg")
    for label, history in (("run", run), ("baseline", base)):
        for h in history:
            if "validation" in h:
                rows.append({"metric": f"validation_{label}", "value": h["validation"], "unit": "deg",
                             "mesh": "held-back meshes", "faces": None, "step": h["step"]})
    print("validation run:", [(h["step"], round(h["validation"], 2)) for h in run if "validation" in h])
    print("validation baseline:", [(h["step"], round(h["validation"], 2)) for h in base if "validation" in h])
    path = write_results(args.name, rows, {"run": str(args.run), "baseline": str(args.baseline),
                                             "note": args.note})
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
