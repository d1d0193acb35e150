"""Scans with ground truth: how the models and the tuned baselines do on simulated depth-camera
scans (:mod:`jaxdenoise.scans`) of the test meshes.

    python -m benchmarks.bench_scans_gt [--views 2] [--scan-model experiments/checkpoints/scans/model.msgpack]

1. Tuning (training meshes only): each available baseline's grid searched
   (``jaxdenoise.baselines.tune``) on scans of four ``synthetic/train`` meshes, two views each
   (seed 1000), scored by mean angular error.
2. Evaluation: ``--views`` scans of every ``synthetic/test`` original (seed 2000; 320 x 240,
   Kinect v1 noise along the rays), scored against the clean scan with the same faces: mean
   angular error (degrees) and mean distance of the vertices to the clean scan's surface (over
   its bounding-box diagonal), for the noisy input, each tuned baseline, ``denoise``'s default
   (routed by the scan's noise reading; its rows name the route), the bundled network alone and
   the scan model (``experiments/configs/scans.py``), each model with free vertex motion and with
   depth-only motion (``DenoiseOptions(camera=...)``: every vertex moves along its ray).

3. The noise estimate of the noise bound (:mod:`jaxdenoise.noise_level`) on every CNR original
   of up to 60k faces, on its clean scan and on its noisy scan (view 0, seed 2000): its
   ``smooth`` and ``planar`` readings over the mean edge length, the evidence for the terrace
   rule (``noise_level.TERRACE_SMOOTH``).

Writes ``benchmarks/results/scans_gt.json``: a row per scan and method, and ``mean`` rows over
the scans (mesh ``all``); ``bars`` says whether the scan model beats every tuned baseline and
whether depth-only motion lowers the vertex distance.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

from benchmarks.common import REPO, meshes_or_say_why, write_results
from jaxdenoise import baselines as jb
from jaxdenoise import mesh, noise_level, pipeline, routing, scans, weights
from jaxdenoise.datasets import CNRDataset
from jaxdenoise.metrics import SurfaceIndex, bounding_box_diagonal, mean_angular_error
from jaxdenoise.options import DenoiseOptions

TUNE_MESHES = ("fandisk", "rockerarm", "elephant", "max_planck")
TUNE_SEED, TEST_SEED = 1000, 2000
SCAN_MODEL = REPO / "experiments" / "checkpoints" / "scans" / "model.msgpack"


def scan_list(dataset: CNRDataset, names, views: int, seed: int) -> list[scans.Scan]:
    originals = [(name, dataset.load_original(name)) for name in names]
    return list(scans.scan_pairs(originals, seed=seed, views_per_mesh=views))


def measure(result, scan: scans.Scan, index: SurfaceIndex, diagonal: float) -> tuple[float, float]:
    distance = index.query(np.asarray(result.vertices))[0].mean() / diagonal
    return mean_angular_error(result, scan.clean), float(distance)


def noise_estimate_rows(root: Path, max_faces: int = 60_000) -> list[dict]:
    """Section 3 of the module docstring."""
    rows = []
    for split in ("train", "test"):
        dataset = CNRDataset(root / "synthetic", split)
        for name in sorted(dataset.originals):
            original = dataset.load_original(name)
            if len(original.faces) > max_faces:
                continue
            scan = next(scans.scan_pairs([(name, original)], seed=TEST_SEED, views_per_mesh=1))
            for kind, m in (("clean", original), ("clean_scan", scan.clean), ("noisy_scan", scan.noisy)):
                prepared = mesh.prepare(m)
                v, f = prepared.vertices, prepared.faces
                edge = mesh.mean_edge_length(v, f)
                for estimate in ("smooth", "planar"):
                    value = getattr(noise_level, f"{estimate}_sigma")(v, f) / edge
                    rows.append({"metric": f"{estimate}_sigma_over_edge", "value": value, "unit": "mean_edge",
                                 "mesh": name, "faces": len(f), "split": split, "kind": kind})
                rows.append({"metric": "noise_sigma_over_edge", "value": noise_level.noise_sigma(v, f) / edge,
                             "unit": "mean_edge", "mesh": name, "faces": len(f), "split": split, "kind": kind})
    return rows


def terrace_rule(rows: list[dict]) -> dict:
    """Where the rule's threshold sits between clean meshes (and clean scans) whose planar reading
    is nothing, and the noisy scans."""
    def smooth_of(kind):
        planar = {r["mesh"]: r["value"] for r in rows if r["metric"] == "planar_sigma_over_edge" and r["kind"] == kind}
        return [r["value"] for r in rows if r["metric"] == "smooth_sigma_over_edge" and r["kind"] == kind
                and planar[r["mesh"]] < noise_level.PLANAR_NOTHING]
    clean = smooth_of("clean") + smooth_of("clean_scan")
    noisy = [r["value"] for r in rows if r["metric"] == "smooth_sigma_over_edge" and r["kind"] == "noisy_scan"]
    return {"threshold": noise_level.TERRACE_SMOOTH, "clean_with_planar_nothing_max_smooth": max(clean, default=None),
            "noisy_scans_min_smooth": min(noisy, default=None), "clean_cases": len(clean), "noisy_cases": len(noisy)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--views", type=int, default=2, help="scans per test mesh")
    parser.add_argument("--scan-model", type=Path, default=SCAN_MODEL, help="the scan model's file")
    parser.add_argument("--test-meshes", default=None, help="comma-separated subset of synthetic/test")
    args = parser.parse_args(argv)
    if args.views < 1:
        parser.error(f"--views must be >= 1, got {args.views}")
    root = meshes_or_say_why()
    if root is None:
        return 0
    chosen = [b for b in map(jb.get, jb.BASELINES) if b.available()]
    tune_scans = scan_list(CNRDataset(root / "synthetic", "train"), TUNE_MESHES, 2, TUNE_SEED)
    pairs = [(s.noisy, s.clean) for s in tune_scans]
    tuned, tuning = {}, []
    for baseline in chosen:
        start = time.perf_counter()
        slow = baseline.name == "sd_filter"
        result = jb.tune(baseline, pairs, "scan", full_limit=0 if slow else 150, coarse_values=2 if slow else 3,
                         starts=1 if slow else 2)
        tuned[baseline.name] = result.params
        tuning.append({"baseline": baseline.name, "params": result.params, "train_angular_error": result.score,
                       "points_scored": len(result.trials), "edges": result.edges,
                       "seconds": time.perf_counter() - start})
        print(f"tuned {baseline.name:12s} {result.score:6.2f} deg {result.params} edges {result.edges}", flush=True)

    # "default": denoise with no network of the caller's, routed by each scan's noise reading
    # (jaxdenoise.routing); "bundled": its first network alone, as the rows before the routes were.
    models = {"default": (None, None), "bundled": weights.load()}
    if args.scan_model.is_file():
        models["scan_model"] = weights.load(args.scan_model)
    else:
        print(f"no scan model at {args.scan_model}: its rows are skipped", flush=True)
    pipeline.enable_compilation_cache()

    test = CNRDataset(root / "synthetic", "test")
    names = args.test_meshes.split(",") if args.test_meshes else sorted(test.originals)
    rows = []
    for scan in scan_list(test, names, args.views, TEST_SEED):
        index, diagonal = SurfaceIndex(scan.clean), bounding_box_diagonal(scan.clean)
        label = f"{scan.name}_scan{scan.view}"

        def record(method, result, seconds=None, **more):
            angular, distance = measure(result, scan, index, diagonal)
            common = {"mesh": label, "faces": len(scan.clean.faces), "method": method, **more}
            rows.append({"metric": "angular_error", "value": angular, "unit": "deg", **common})
            rows.append({"metric": "vertex_distance", "value": distance, "unit": "bbox_diagonal", **common})
            if seconds is not None:
                rows.append({"metric": "seconds", "value": seconds, "unit": "s", **common})
            print(f"{label:22s} {method:24s} {angular:6.2f} deg {distance:.2e}", flush=True)

        record("noisy", scan.noisy)
        for baseline in chosen:
            start = time.perf_counter()
            result = baseline(scan.noisy, **tuned[baseline.name])
            record(baseline.name, result, time.perf_counter() - start)
        camera = tuple(float(x) for x in scan.camera_position)
        route = pipeline.route_taken(scan.noisy).name
        for name, (params, config) in models.items():
            for motion, options in (("free", DenoiseOptions()), ("depth_only", DenoiseOptions(camera=camera))):
                start = time.perf_counter()
                result = pipeline.denoise(scan.noisy, params, config, options)
                record(f"{name}_{motion}", result, time.perf_counter() - start,
                       **({"route": route} if params is None else {}))

    estimates = noise_estimate_rows(root)
    rows += estimates
    by_method = defaultdict(lambda: defaultdict(list))
    for row in rows:
        if row["metric"] in ("angular_error", "vertex_distance") and "method" in row:
            by_method[row["method"]][row["metric"]].append(row["value"])
    n_scans = len({row["mesh"] for row in rows if "method" in row})
    means = {}
    for method, metrics in by_method.items():
        for metric, values in metrics.items():
            means[(method, metric)] = float(np.mean(values))
            rows.append({"metric": f"mean_{metric}", "value": means[(method, metric)],
                         "unit": "deg" if metric == "angular_error" else "bbox_diagonal", "mesh": "all",
                         "faces": None, "method": method, "scans": n_scans})
    bars = {}
    if "scan_model" in models:
        best = min(means[(b.name, "angular_error")] for b in chosen)
        bars["scan_model_beats_every_tuned_baseline"] = means[("scan_model_depth_only", "angular_error")] < best \
            and means[("scan_model_free", "angular_error")] < best
        bars["depth_only_lowers_vertex_distance"] = all(
            means[(f"{m}_depth_only", "vertex_distance")] < means[(f"{m}_free", "vertex_distance")] for m in models)
    extra = {"tuning": {"train_meshes": list(TUNE_MESHES), "views": 2, "seed": TUNE_SEED, "results": tuning},
             "test": {"views": args.views, "seed": TEST_SEED, "settings": scans.ScanSettings().__dict__},
             "models": {name: routing.hashes() if name == "default" else
                        weights.sha256(None if name == "bundled" else args.scan_model) for name in models},
             "bars": bars,
             "terrace_rule": terrace_rule(estimates)}
    path = write_results("scans_gt", rows, extra)
    print("\nmean over", n_scans, "scans:")
    for method in by_method:
        print(f"  {method:24s} {means[(method, 'angular_error')]:6.2f} deg  {means[(method, 'vertex_distance')]:.2e}")
    print("bars:", bars)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
