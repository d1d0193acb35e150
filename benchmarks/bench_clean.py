"""Do no harm: what denoising does to a mesh that has no noise.

    python -m benchmarks.bench_clean [--primitives-only] [--name NAME]

Inputs: every clean original of ``synthetic/test`` (skipped without the reference meshes) and
low-poly primitives of ``trimesh.creation`` (boxes, cylinders and cones at 8-64 sections,
capsules, icospheres at subdivisions 0-3, a torus, extruded polygons). Methods: ``denoise`` at
its defaults, the same with ``noise_bound=None`` (the pipeline without the do-no-harm bound, for
the mechanism), and the bilateral baseline at its parameters tuned for n1
(``quality_bars.tuned_params``). Metrics against the input, per mesh and method: the largest
vertex displacement and the vertex-to-surface Hausdorff distance (exact, both ways), each over
the input's bounding-box diagonal, and the mean angular error of the face normals. Also per mesh:
the noise estimate (``noise_level.noise_sigma`` over the mean edge length) and the network's raw
normals against the input's (mean and largest angle).

Targets (issue 24): at most 0.5% of the diagonal and 1 degree, and never worse than the bilateral
baseline on the same input. Writes ``benchmarks/results/clean.json`` (``NAME.json``): one row per
mesh, method and metric, then summary rows: per method and metric the worst case, and how many
meshes meet each target and all of them.
"""

from __future__ import annotations

import argparse

import numpy as np
import trimesh

from benchmarks.common import meshes_dir, result_name, write_results
from benchmarks.quality_bars import tuned_params
from jaxdenoise import baselines, mesh, metrics, noise_level, pipeline, weights
from jaxdenoise.datasets import CNRDataset

TARGETS = {"max_displacement": 0.005, "hausdorff_distance": 0.005, "angular_error": 1.0}
UNITS = {"max_displacement": "bbox_diagonal", "hausdorff_distance": "bbox_diagonal", "angular_error": "deg"}
METHODS = ("denoise", "denoise_unbounded", "bilateral")


def extruded(outline, triangles, height) -> trimesh.Trimesh:
    """A prism over a triangulated polygon (no shapely needed)."""
    return trimesh.creation.extrude_triangulation(np.asarray(outline, dtype=float), np.asarray(triangles), height)


def primitives() -> dict[str, trimesh.Trimesh]:
    """The low-poly CAD-like test shapes, by name."""
    shapes = {"box": trimesh.creation.box(), "box_4x1x0.5": trimesh.creation.box(extents=[4.0, 1.0, 0.5])}
    for sections in (8, 16, 32, 64):
        shapes[f"cylinder_{sections}"] = trimesh.creation.cylinder(radius=1.0, height=2.0, sections=sections)
        shapes[f"cone_{sections}"] = trimesh.creation.cone(radius=1.0, height=2.0, sections=sections)
    shapes["capsule_8"] = trimesh.creation.capsule(height=2.0, radius=0.5, count=[8, 8])
    shapes["capsule_32"] = trimesh.creation.capsule(height=2.0, radius=0.5, count=[32, 32])
    for level in range(4):
        shapes[f"icosphere_{level}"] = trimesh.creation.icosphere(subdivisions=level)
    shapes["torus"] = trimesh.creation.torus(major_radius=1.0, minor_radius=0.3)
    shapes["extruded_pentagon"] = extruded([(0, 0), (2, 0), (2, 1), (1, 1.5), (0, 1)], [[0, 1, 2], [0, 2, 3], [0, 3, 4]], 0.5)
    shapes["extruded_L"] = extruded([(0, 0), (2, 0), (2, 0.5), (0.5, 0.5), (0.5, 2), (0, 2)],
                                    [[0, 1, 2], [0, 2, 3], [0, 3, 5], [3, 4, 5]], 0.3)
    return shapes


def harm(result: trimesh.Trimesh, given: trimesh.Trimesh) -> dict[str, float]:
    """The three measures of the module docstring for ``result`` against the clean ``given``."""
    diagonal = metrics.bounding_box_diagonal(given)
    moved = np.linalg.norm(np.asarray(result.vertices) - np.asarray(given.vertices), axis=1)
    used = np.unique(np.asarray(given.faces))
    hausdorff = max(metrics.point_to_surface_distances(np.asarray(result.vertices)[used], given).max(),
                    metrics.point_to_surface_distances(np.asarray(given.vertices)[used], result).max())
    return {"max_displacement": float(moved[used].max() / diagonal), "hausdorff_distance": float(hausdorff / diagonal),
            "angular_error": metrics.mean_angular_error(result, given)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--primitives-only", action="store_true", help="skip the synthetic/test originals")
    parser.add_argument("--name", type=result_name, default="clean", help="benchmarks/results/NAME.json")
    args = parser.parse_args(argv)
    pipeline.enable_compilation_cache()
    params, config = weights.resolve(None, None)
    bilateral, bilateral_params = baselines.get("bilateral"), tuned_params("bilateral")["n1"]
    cases = [(name, shape, "primitive") for name, shape in primitives().items()]
    root = meshes_dir()
    if root is None or args.primitives_only:
        print("synthetic/test originals skipped" + ("" if args.primitives_only else ": reference meshes not found"))
    else:
        test = CNRDataset(root / "synthetic", "test")
        cases += [(name, test.load_original(name), "test_original") for name in sorted(test.originals)]
    rows = []
    for name, given, kind in cases:
        faces = np.asarray(given.faces)
        common = {"mesh": name, "faces": len(faces), "kind": kind}
        prepared = mesh.prepare(given)
        sigma = noise_level.noise_sigma(prepared.vertices, prepared.faces)
        raw = metrics.angular_errors_of_normals(pipeline.predict_normals(prepared, params, config),
                                                mesh.face_normals_and_areas(prepared.vertices, prepared.faces)[0])
        estimates = [{"metric": "noise_sigma_estimate", "value": sigma / mesh.mean_edge_length(prepared.vertices, faces),
                  "unit": "mean_edge_length", **common},
                     {"metric": "raw_normals_mean_angle_to_input", "value": float(raw.mean()), "unit": "deg", **common},
                     {"metric": "raw_normals_max_angle_to_input", "value": float(raw.max()), "unit": "deg", **common}]
        rows += estimates
        results = {"denoise": pipeline.denoise(given),
                   "denoise_unbounded": pipeline.denoise(given, options=pipeline.DenoiseOptions(noise_bound=None)),
                   "bilateral": bilateral(given, **bilateral_params)}
        measured = {method: harm(result, given) for method, result in results.items()}
        for method, values in measured.items():
            for metric, value in values.items():
                row = {"metric": metric, "value": value, "unit": UNITS[metric], **common, "method": method,
                       "target": TARGETS[metric], "met": value <= TARGETS[metric]}
                if method == "denoise":
                    row["not_worse_than_bilateral"] = value <= measured["bilateral"][metric]
                rows.append(row)
        print(f"{name:18s} {len(faces):6d} faces  sigma/edge {estimates[0]['value']:.4f}  raw {raw.mean():5.2f} deg  "
              + "  ".join(f"{m}: " + " ".join(f"{v:.4f}" for v in measured[m].values()) for m in METHODS), flush=True)
    rows += summary(rows)
    path = write_results(args.name, rows, {"targets": TARGETS, "bilateral_params": bilateral_params})
    print(f"wrote {path}")
    return 0


def summary(rows: list[dict]) -> list[dict]:
    """Per method and metric, the worst case and how many meshes meet the target; for denoise,
    how many are no worse than the bilateral baseline and how many meet everything."""
    out = []
    meshes = sorted({r["mesh"] for r in rows if "method" in r})
    for method in METHODS:
        for metric in TARGETS:
            mine = [r for r in rows if r.get("method") == method and r["metric"] == metric]
            worst = max(mine, key=lambda r: r["value"])
            out.append({"metric": f"worst_{metric}", "value": worst["value"], "unit": UNITS[metric],
                        "mesh": worst["mesh"], "faces": worst["faces"], "method": method,
                        "target": TARGETS[metric], "met": worst["met"]})
            out.append({"metric": f"meshes_meeting_{metric}", "value": sum(r["met"] for r in mine), "unit": "meshes",
                        "mesh": "all", "faces": None, "method": method, "of": len(mine)})
    denoise = [r for r in rows if r.get("method") == "denoise"]
    not_worse = {m: all(r["not_worse_than_bilateral"] for r in denoise if r["mesh"] == m) for m in meshes}
    every = {m: all(r["met"] for r in denoise if r["mesh"] == m) and not_worse[m] for m in meshes}
    out.append({"metric": "meshes_not_worse_than_bilateral", "value": sum(not_worse.values()), "unit": "meshes",
                "mesh": "all", "faces": None, "method": "denoise", "of": len(meshes),
                "missed": [m for m, ok in not_worse.items() if not ok]})
    out.append({"metric": "meshes_meeting_every_target", "value": sum(every.values()), "unit": "meshes",
                "mesh": "all", "faces": None, "method": "denoise", "of": len(meshes),
                "missed": [m for m, ok in every.items() if not ok]})
    return out


if __name__ == "__main__":
    raise SystemExit(main())
