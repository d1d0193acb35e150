"""Every classic baseline at its tuned parameters: the table the learned model must beat.

    python -m benchmarks.bench_baselines [--draws 3] [--tune-meshes fandisk,rockerarm,elephant,max_planck]

1. Tuning (training meshes only): for each noise level n1, n2, n3 and each available baseline,
   a coordinate search over ``Baseline.grid`` (``jaxdenoise.baselines.tune``) on fresh noise drawn
   on a subset of ``synthetic/train`` originals (one draw each), scored by mean angular error. Each
   chosen value that sits on an end of its grid list is flagged in the results.
2. Evaluation: each baseline at its level's tuned parameters on every ``synthetic/test``
   original with ``--draws`` fresh noise draws per level, and on the two real noisy test pairs
   (sharp_sphere_n3, nicolo_n2). The noisy input itself is reported as baseline ``noisy``.

Writes ``benchmarks/results/baselines.json`` (rows: metric, value, unit, mesh, faces, level,
baseline, draw, source) and ``benchmarks/results/baselines.md``.

``--baselines A,B --keep-others`` reruns only those baselines and keeps every other baseline's
rows and tuning from the committed file (the file's ``kept`` says which, and from which run): for
a change to one baseline where the others, optional and slow, are not installed here.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import defaultdict

import numpy as np

from benchmarks.common import RESULTS, meshes_dir, write_results
from benchmarks.quality_bars import LEVELS, test_seed
from jaxdenoise import baselines as jb
from jaxdenoise.datasets import CNRDataset
from jaxdenoise.metrics import SurfaceIndex, bounding_box_diagonal, mean_angular_error

# Cheap to tune, varied: CAD (fandisk, rockerarm), smooth (elephant), detailed (max_planck).
DEFAULT_TUNE = "fandisk,rockerarm,elephant,max_planck"
# Baselines whose numbers should not be read as the method's best: name -> why (shown in the table).
UNRELIABLE = {
    "sd_filter": "MeshDenoiser reads our option file as written (it echoes each value; the old file was "
                 "read correctly too, its MeshUpdateMethod line was simply ignored). The old grid (Lambda "
                 "0.1-1, Nu 0.25) was far too narrow for our noise; the wider one (Lambda 0.1-30, Nu 0.25-2.5, "
                 "1-5 outer iterations) brings fresh n3 from 13.1 to 8.6 degrees, best of all on CAD-like "
                 "meshes (joint, part_Lp), but it is still 2-5 degrees behind HC on armadillo, grayloc and "
                 "carter100K, and its n3 optimum sits on the top of the Lambda and Nu lists. It gets the "
                 "cheapest search (a 2-values-per-list coarse grid and one coordinate run) and one noise draw "
                 "per test mesh: read its column as a lower bound on SD filtering, not a fully tuned peer.",
}


def measure(result, original, index: SurfaceIndex, diagonal: float) -> tuple[float, float]:
    distance = index.query(np.asarray(result.vertices))[0].mean() / diagonal
    return mean_angular_error(result, original), float(distance)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--draws", type=int, default=3, help="fresh noise draws per test mesh and level")
    parser.add_argument("--slow-draws", type=int, default=1, help="draws for the slow sd_filter peer")
    parser.add_argument("--tune-meshes", default=DEFAULT_TUNE, help="comma-separated synthetic/train names")
    parser.add_argument("--baselines", default=None, help="comma-separated subset (default: every available one)")
    parser.add_argument("--test-meshes", default=None, help="comma-separated subset of synthetic/test")
    parser.add_argument("--keep-others", action="store_true",
                        help="with --baselines: keep the other baselines' rows and tuning from the committed file")
    args = parser.parse_args(argv)
    if args.keep_others and (args.baselines is None or args.test_meshes is not None):
        parser.error("--keep-others needs --baselines, and every test mesh (no --test-meshes)")
    committed = None
    if args.keep_others:  # checked before the run, not after it
        if not (RESULTS / "baselines.json").is_file():
            parser.error(f"--keep-others: no committed {RESULTS / 'baselines.json'} to keep rows from")
        committed = json.loads((RESULTS / "baselines.json").read_text())
        if committed["draws"] != args.draws or committed["tuning"]["train_meshes"] != args.tune_meshes.split(","):
            parser.error(f"--keep-others: the committed file has {committed['draws']} draws and tuning meshes "
                         f"{committed['tuning']['train_meshes']}; this run {args.draws} and {args.tune_meshes}")

    root = meshes_dir()
    if root is None:
        print("no meshes: set JAXDENOISE_MESHES or provide ../shared/meshes", file=sys.stderr)
        return 1
    names = args.baselines.split(",") if args.baselines else list(jb.BASELINES)
    chosen = []
    for name in names:
        baseline = jb.get(name)
        if baseline.available():
            chosen.append(baseline)
        else:
            print(f"skipped: {baseline.missing}", flush=True)

    train = CNRDataset(root / "synthetic", "train")
    test = CNRDataset(root / "synthetic", "test")
    tune_names = args.tune_meshes.split(",")
    tuned: dict[tuple[str, str], dict] = {}
    tuning_rows = []
    for level in LEVELS:
        pairs = [(p.noisy, p.original) for p in train.fresh_pairs(level, seed=1000, names=tune_names)]
        for baseline in chosen:
            start = time.perf_counter()
            # sd_filter costs seconds a point: never a full product grid for it.
            slow = baseline.name == "sd_filter"
            result = jb.tune(baseline, pairs, level, full_limit=0 if slow else 150, coarse_values=2 if slow else 3,
                             starts=1 if slow else 2)
            tuned[(baseline.name, level)] = result.params
            tuning_rows.append({"baseline": baseline.name, "level": level, "params": result.params,
                                "train_angular_error": result.score, "points_scored": len(result.trials),
                                "rounds": result.rounds, "edges": result.edges, "edge_gaps": result.edge_gaps,
                                "seconds": time.perf_counter() - start})
            print(f"tuned {baseline.name:16s} {level}: {result.score:6.2f} deg  {result.params}"
                  f"  edges {result.edges}  ({len(result.trials)} points, {time.perf_counter() - start:.0f} s)",
                  flush=True)

    rows = []

    def record(mesh, faces, level, baseline, draw, source, angular, distance, seconds):
        common = {"mesh": mesh, "faces": faces, "level": level, "baseline": baseline, "draw": draw, "source": source}
        rows.append({"metric": "angular_error", "value": angular, "unit": "deg", **common})
        rows.append({"metric": "vertex_distance", "value": distance, "unit": "bbox_diagonal", **common})
        if seconds is not None:
            rows.append({"metric": "seconds", "value": seconds, "unit": "s", **common})

    def run_all(name, noisy, original, index, diagonal, level, draw, source):
        faces = len(original.faces)
        record(name, faces, level, "noisy", draw, source, *measure(noisy, original, index, diagonal), None)
        for baseline in chosen:
            if baseline.name == "sd_filter" and isinstance(draw, int) and draw >= args.slow_draws:
                continue
            start = time.perf_counter()
            result = baseline(noisy, **tuned[(baseline.name, level)])
            seconds = time.perf_counter() - start
            angular, distance = measure(result, original, index, diagonal)
            record(name, faces, level, baseline.name, draw, source, angular, distance, seconds)
            print(f"{name:12s} {level} {draw} {baseline.name:16s} {angular:6.2f} deg {distance:.2e} {seconds:6.2f} s",
                  flush=True)

    test_names = args.test_meshes.split(",") if args.test_meshes else sorted(test.originals)
    for name in test_names:
        original = test.load_original(name)
        index, diagonal = SurfaceIndex(original), bounding_box_diagonal(original)
        for level in LEVELS:
            for pair in test.fresh_pairs(level, seed=test_seed(level), draws=args.draws, names=[name]):
                run_all(name, pair.noisy, original, index, diagonal, level, pair.draw, "fresh")
    for pair in test:
        index, diagonal = SurfaceIndex(pair.original), bounding_box_diagonal(pair.original)
        run_all(pair.name, pair.noisy, pair.original, index, diagonal, pair.level, "file", "real")

    grids = {b.name: b.grid for b in chosen}
    kept = None
    if committed is not None:
        kept = keep_others(committed, {b.name for b in chosen}, rows, tuning_rows, grids)
        print(f"kept from the committed file ({committed['date']}): {', '.join(kept['baselines'])}", flush=True)

    extra = {"tuning": {"train_meshes": tune_names, "draws_per_mesh": 1, "score": "mean angular error",
                        "search": "jaxdenoise.baselines.tune: full product grid up to 150 points (never for sd_filter), else a coarse "
                                  "product grid (3 values per list; 2 for sd_filter), coordinate searches from its 2 "
                                  "best points (1 for sd_filter) and from the defaults, then a diagonal polish",
                        "grids": grids, "results": tuning_rows},
             "unreliable": UNRELIABLE,
             "draws": args.draws, "sd_filter_draws": args.slow_draws,
             **({"kept": kept} if kept else {})}
    path = write_results("baselines", rows, extra)
    (RESULTS / "baselines.md").write_text(markdown(rows, tuning_rows, grids))
    print(f"wrote {path} and {RESULTS / 'baselines.md'}")
    return 0


def keep_others(committed: dict, ran: set[str], rows: list[dict], tuning_rows: list[dict], grids: dict) -> dict:
    """Adds to this run's ``rows``, ``tuning_rows`` and ``grids`` those of every baseline in the
    ``committed`` results that this run did not score (``ran``; the noisy input is always scored
    again), and returns the record of what was kept and from which run."""
    others = sorted({r["baseline"] for r in committed["rows"]} - set(ran) - {"noisy"})
    rows += [r for r in committed["rows"] if r["baseline"] in others]
    tuning_rows += [t for t in committed["tuning"]["results"] if t["baseline"] in others]
    grids.update({name: committed["tuning"]["grids"][name] for name in others})
    return {"baselines": others, "date": committed["date"], "command": committed["command"],
            "machine": committed["machine"]}


def markdown(rows: list[dict], tuning_rows: list[dict], grids: dict | None = None) -> str:
    """Mean over draws per mesh and level; columns angular error / vertex distance / seconds."""
    table = defaultdict(list)
    for row in rows:
        table[(row["source"], row["mesh"], row["faces"], row["level"], row["baseline"], row["metric"])].append(row["value"])
    baselines = sorted({r["baseline"] for r in rows}, key=lambda b: (b != "noisy", b))
    header = [f"{b} *" if b in UNRELIABLE else b for b in baselines]
    keys = sorted({(s, m, f, lv) for (s, m, f, lv, _, _) in table}, key=lambda k: (k[0] != "fresh", k[3], k[1]))
    lines = ["# Classic baselines at tuned parameters", "",
             "Mean angular error (degrees) / mean vertex-to-surface distance (x1e-3 bounding-box diagonal) / "
             "seconds per mesh, averaged over the noise draws (`fresh`: noise drawn by jaxdenoise.noise.add_noise; "
             "`real`: the dataset's own noisy file). Generated by benchmarks/bench_baselines.py.", "",
             "| source | mesh | faces | level | " + " | ".join(header) + " |",
             "|---|---|---|---|" + "---|" * len(baselines)]
    averages = defaultdict(list)
    for key in keys:
        cells = []
        for b in baselines:
            a = table.get((*key, b, "angular_error"))
            d = table.get((*key, b, "vertex_distance"))
            s = table.get((*key, b, "seconds"))
            if a is None:
                cells.append("-")
                continue
            averages[(key[0], key[3], b)].append(np.mean(a))
            cells.append(f"{np.mean(a):.2f} / {1e3 * np.mean(d):.3f}" + (f" / {np.mean(s):.1f}s" if s else ""))
        lines.append(f"| {key[0]} | {key[1]} | {key[2]} | {key[3]} | " + " | ".join(cells) + " |")
    lines += ["", "## Mean angular error over meshes (degrees)", "", "| source | level | " + " | ".join(header) + " |",
              "|---|---|" + "---|" * len(baselines)]
    for source, level in sorted({(k[0], k[1]) for k in averages}, key=lambda k: (k[0] != "fresh", k[1])):
        cells = [f"{np.mean(averages[(source, level, b)]):.2f}" if averages.get((source, level, b)) else "-" for b in baselines]
        lines.append(f"| {source} | {level} | " + " | ".join(cells) + " |")
    flagged = [b for b in baselines if b in UNRELIABLE]
    if flagged:
        lines += ["", "## Unreliable columns", ""] + [f"- **{b}** (marked `*`): {UNRELIABLE[b]}" for b in flagged]
    lines += ["", "## Tuned parameters (synthetic/train subset, angular error on training noise)", "",
              "Full product-grid search where it has at most 150 points, else a coarse product grid (3 values per list; 2 for sd_filter), coordinate searches from its 2 best points (1 for sd_filter) and from the defaults, then a diagonal polish (two lists one step at once), over each baseline's grid (`jaxdenoise.baselines.BASELINES[name].grid`, listed "
              "below). `on grid edge`: searched parameters whose chosen value is the first (low) or last (high) "
              "value of its list, with the training-error gap to the next value inside (degrees; a small gap "
              "means the error is flat there). `-`: every chosen value is interior. A low edge at 1 step or iteration is a natural limit.", "",
              "| baseline | level | train error | points | on grid edge | params |", "|---|---|---|---|---|---|"]
    for t in tuning_rows:
        edges = ", ".join(f"{k}={t['params'][k]} ({side}, +{t['edge_gaps'][k]:.2f})" for k, side in t["edges"].items())
        lines.append(f"| {t['baseline']} | {t['level']} | {t['train_angular_error']:.2f} | {t['points_scored']} | "
                     f"{edges or '-'} | " + ", ".join(f"{k}={v}" for k, v in t["params"].items()) + " |")
    if grids:
        lines += ["", "### Grids", ""] + [f"- {name}: " + "; ".join(f"{k} {v}" for k, v in grid.items())
                                          for name, grid in grids.items()]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    raise SystemExit(main())
