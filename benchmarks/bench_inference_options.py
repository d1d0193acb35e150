"""The two settings of ``denoise`` that trade time or smoothing for accuracy, chosen on training
meshes, which the test set's scores then do not choose: whether to average the network over the
sign choices of its frame (``DenoiseOptions.frame_averaging``), and how many vertex-update
iterations to run (``DenoiseOptions.iterations``).

    python -m benchmarks.bench_inference_options [--model PATH] [--averaging none,signs]
        [--iterations 5,10,15,20,30,45,60,100] [--split validation|fit|train] [--name NAME]

The network's normals depend on the orientation of the frame it works in. Its principal axes
are defined only up to their signs, which the frame picks by the third moments, arbitrarily
where a shape is nearly symmetric; ``signs`` averages the unit normals over all four
right-handed choices (four passes), ``none`` is one pass. The meshes: by default the training
meshes the bundled model's stages held back for validation (the ``bundled`` configuration's
split), with one fresh noise draw per level that no other benchmark uses; ``--split train`` (all
the training meshes, ``--name inference_options_train``) is where ``denoise``'s iterations were
chosen.

The paper runs 60 iterations of the vertex update, "chosen empirically as increasing it further
has no visible effect for most use cases" (section 6.3). With normals that are not exact, each
iteration also moves vertices towards their errors, so fewer may end better.

Per mesh, level and averaging: the mean angular error of the raw normals, and after each number
of vertex-update iterations the mean angular error and the mean distance of the vertices to the
clean surface (a smaller angular error bought by leaving the vertices noisier would show there);
their means over the cases. Per averaging: the warm time of a whole ``denoise`` call on the
largest of the meshes, and its ratio to the first averaging listed, measured in the same run.
The refinement after the update is left out here (``bench_refinement`` chooses it).

Writes ``benchmarks/results/NAME.json`` (default NAME: inference_options).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from benchmarks.common import meshes_or_say_why, result_name, write_results
from benchmarks.quality_bars import LEVELS, model_and_about
from experiments.configs import get_config
from jaxdenoise import mesh, metrics, pipeline, training, vertex_update
from jaxdenoise.datasets import CNRDataset, fresh_pairs

SEED = 5000  # noise seeds 5000 + level index: draws no other benchmark uses
TIMING_RUNS = 3


def training_splits(root: Path) -> dict[str, list[str]]:
    """``{"fit": [...], "validation": [...]}``: the names of the CNR training meshes that the
    bundled model's stages trained on and held back (the ``bundled`` configuration's
    ``validation_meshes`` and seed)."""
    config = get_config("bundled")
    # split_validation draws positions in a list sorted by name, as training's mesh list is, so the
    # sorted names split as the training did without loading a mesh.
    names = sorted(CNRDataset(root / "synthetic", "train").originals)
    fit, held = training.split_validation(names, config.validation_meshes, config.train.seed)
    return {"fit": fit, "validation": held}


def model_and_training_meshes(model: Path | None, split: str):
    """``(params, config, about, root, names)`` for a benchmark that chooses an option of
    ``denoise`` on the training meshes: the model (:func:`benchmarks.quality_bars.model_and_about`;
    the bundled one for None), the reference meshes' folder, and the names of the ``split``:
    ``"validation"`` or ``"fit"`` (:func:`training_splits`), or ``"train"``, all of them. None,
    after saying why, where the meshes are absent."""
    root = meshes_or_say_why()
    if root is None:
        return None
    pipeline.enable_compilation_cache()
    params, config, about = model_and_about(model)
    splits = training_splits(root)
    names = sorted(splits["fit"] + splits["validation"]) if split == "train" else splits[split]
    return params, config, about, root, names


def whole_numbers(text: str) -> list[int]:
    """``"1,2,4"`` -> ``[1, 2, 4]``; every number at least 1."""
    try:
        numbers = [int(c) for c in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected whole numbers >= 1, got {text!r}") from None
    if min(numbers) < 1:
        raise argparse.ArgumentTypeError(f"expected whole numbers >= 1, got {text!r}")
    return numbers


def averaging_settings(text: str) -> list[str]:
    """``"none,signs"`` -> the same names, each one of ``pipeline.FRAME_AVERAGING``."""
    names = text.split(",")
    for name in names:
        if name not in pipeline.FRAME_AVERAGING:
            raise argparse.ArgumentTypeError(
                f"averaging must be one of {', '.join(pipeline.FRAME_AVERAGING)}, got {name!r}")
    return names


def options_for(setting: str, iterations: int | None = None) -> pipeline.DenoiseOptions:
    """``DenoiseOptions`` for an averaging setting (``iterations``: denoise's default if None),
    without the refinement after the vertex update."""
    changes = {"refinement": "none"}
    if iterations is not None:
        changes["iterations"] = iterations
    return pipeline.DenoiseOptions(frame_averaging=setting, **changes)


def errors_by_setting(params, config, noisy, original, index, settings: list[str], iterations: list[int]) -> dict:
    """``{setting: (raw normals error, {iterations: (angular error, vertex distance)})}``: degrees,
    and the mean distance of the result's vertices to the clean surface (``index``, a
    ``metrics.SurfaceIndex`` of it) over its bounding-box diagonal. The mesh is prepared once,
    the network run once for each averaging setting."""
    prepared = mesh.prepare(noisy)
    truth = mesh.face_normals_and_areas(np.asarray(original.vertices), np.asarray(original.faces))[0]
    diagonal = metrics.bounding_box_diagonal(original)
    out = {}
    for setting in settings:
        normals = pipeline.predict_normals(prepared, params, config, options_for(setting))
        after = {}
        for steps in iterations:
            vertices = vertex_update.update_vertices(prepared.vertices, prepared.faces, normals, iterations=steps)
            result = prepared.to_trimesh(vertices, np.asarray(noisy.faces))
            distance = float(index.query(np.asarray(result.vertices))[0].mean() / diagonal)
            after[steps] = (metrics.mean_angular_error(result, original), distance)
        out[setting] = (float(metrics.angular_errors_of_normals(normals, truth).mean()), after)
    return out


def warm_seconds(params, config, noisy, setting: str) -> float:
    """Median wall time of ``denoise`` with an averaging setting, after one untimed call."""
    options = options_for(setting)
    pipeline.denoise(noisy, params, config, options)
    times = []
    for _ in range(TIMING_RUNS):
        start = time.perf_counter()
        pipeline.denoise(noisy, params, config, options)
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", type=Path, help="a model file or checkpoint (default: the bundled model)")
    parser.add_argument("--averaging", type=averaging_settings, default=list(pipeline.FRAME_AVERAGING),
                        help="frame averaging settings, comma-separated (default: %s)" % ",".join(pipeline.FRAME_AVERAGING))
    parser.add_argument("--iterations", type=whole_numbers, default=[5, 10, 15, 20, 30, 45, 60, 100],
                        help="vertex-update iterations (default: 5,10,15,20,30,45,60,100)")
    parser.add_argument("--split", choices=("validation", "fit", "train"), default="validation",
                        help="the held-back training meshes (default); the ones trained on, whose normals are "
                             "better than new meshes get; or all the training meshes (both)")
    parser.add_argument("--name", type=result_name, default="inference_options")
    args = parser.parse_args(argv)
    found = model_and_training_meshes(args.model, args.split)
    if found is None:
        return 0
    params, config, about, root, names = found
    dataset = CNRDataset(root / "synthetic", "train")
    rows = []
    raw_sums = {a: 0.0 for a in args.averaging}
    after_sums = {(a, i): np.zeros(2) for a in args.averaging for i in args.iterations}
    largest = None
    for name in names:
        original = dataset.load_original(name)
        index = metrics.SurfaceIndex(original)
        for level in LEVELS:
            noisy = fresh_pairs([(name, original)], level, seed=SEED + LEVELS.index(level), draws=1)[0].noisy
            if largest is None or len(noisy.faces) > len(largest[2].faces):
                largest = (name, level, noisy)
            errors = errors_by_setting(params, config, noisy, original, index, args.averaging, args.iterations)
            for setting, (raw, after) in errors.items():
                raw_sums[setting] += raw
                common = {"mesh": name, "faces": len(original.faces), "level": level, "frame_averaging": setting, **about}
                rows.append({"metric": "angular_error_raw_normals", "value": raw, "unit": "deg", **common})
                for steps, (angle, distance) in after.items():
                    after_sums[setting, steps] += (angle, distance)
                    rows += [{"metric": "angular_error", "value": angle, "unit": "deg", "iterations": steps, **common},
                             {"metric": "vertex_distance", "value": distance, "unit": "bbox_diagonal",
                              "iterations": steps, **common}]
                print(f"{name:10s} {level} {setting:8s}  raw {raw:5.2f}  after "
                      + "  ".join(f"{steps}: {angle:5.2f}" for steps, (angle, _) in after.items()), flush=True)
    cases = len(names) * len(LEVELS)
    for setting in args.averaging:
        common = {"mesh": args.split, "faces": None, "level": "all", "frame_averaging": setting, "cases": cases, **about}
        rows.append({"metric": "angular_error_raw_normals_mean", "value": raw_sums[setting] / cases, "unit": "deg", **common})
        for steps in args.iterations:
            angle, distance = after_sums[setting, steps] / cases
            rows += [{"metric": "angular_error_mean", "value": float(angle), "unit": "deg", "iterations": steps, **common},
                     {"metric": "vertex_distance_mean", "value": float(distance), "unit": "bbox_diagonal",
                      "iterations": steps, **common}]
    name, level, noisy = largest
    seconds = {setting: warm_seconds(params, config, noisy, setting) for setting in args.averaging}
    for setting, value in seconds.items():
        common = {"mesh": name, "faces": len(noisy.faces), "level": level, "frame_averaging": setting, **about}
        rows += [{"metric": "denoise_seconds_warm", "value": value, "unit": "s", "runs": TIMING_RUNS, **common},
                 {"metric": "denoise_seconds_ratio_to_first_averaging", "value": value / seconds[args.averaging[0]],
                  "unit": "1", "first_averaging": args.averaging[0], **common}]
        print(f"{setting:8s}: denoise {value:.2f} s on {name} ({len(noisy.faces)} faces)", flush=True)
    for column, what in enumerate(("angular error (deg)", "vertex distance (1e-3 of the diagonal)")):
        print(f"mean {what} over the {args.split} cases after the vertex update (rows: frame averaging; columns: iterations)")
        print("         " + "".join(f"{steps:>8d}" for steps in args.iterations))
        for setting in args.averaging:
            print(f"{setting:8s} " + "".join(f"{after_sums[setting, steps][column] / cases * (1e3 if column else 1):8.3f}"
                                            for steps in args.iterations))
    path = write_results(args.name, rows, {"averaging": args.averaging, "iterations": args.iterations,
                                           "split": args.split, "meshes": names})
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
