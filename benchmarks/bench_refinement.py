"""Chooses the bilateral refinement after the vertex update (``DenoiseOptions.refinement``,
:mod:`jaxdenoise.refinement`) on the training meshes, as the tuned baselines choose theirs.

    python -m benchmarks.bench_refinement [--model PATH] [--first-stage PATH] [--split train|validation|fit]
        [--levels n1 n2 n3] [--name NAME]
    python -m benchmarks.bench_refinement --by-level NAME [NAME ...] --name NAME

Per training mesh and level (one fresh noise draw, the draws of ``bench_inference_options``, which
no test-set benchmark uses): the network once, the vertex update at ``denoise``'s iterations, then
every setting of the grid (the bilateral filter's spatial and range deviations and passes, and the
iterations of the second vertex update) on that result, and ``none``. Rows: the mean angular
error and the mean distance of the vertices to the clean surface (over its bounding-box
diagonal), per case and setting, and their means over the cases. The setting with the lowest mean
angular error is the one :data:`jaxdenoise.refinement.REFINEMENT` must hold (a test checks it).

The adaptive refinement: each case's flat share (:func:`jaxdenoise.refinement.flat_share` of the
mesh after the vertex update), then the threshold and the two settings (one above it, one at or
below) with the lowest mean angular error over the cases, the one
:data:`jaxdenoise.refinement.ADAPTIVE` must hold (a test checks it). How well either choice carries
to meshes it was not chosen on: leave one mesh out (its three levels), choose on the others,
score the one left out, over all of them (rows ``*_left_out``).

With ``--first-stage``, a cascade, as ``bench_quality --first-stage`` scores it: that model's
network and the vertex update run first and ``--model`` runs on their output, so the refinement is
chosen for what the cascade leaves. With ``--levels``, only those levels' cases (each with the
draw it has in a full run), as for a model that a router sends only those readings.

With ``--by-level``, nothing is run: the files of earlier runs are read, and each case is scored at
the adaptive rule its file chose and with no refinement, per level (rows
``adaptive_angular_error_level_mean`` and ``none_angular_error_level_mean``, one per file and
level), so that two models' pipelines can be weighed level by level where their refinements were
chosen, without a test-set look. Also per level: the adaptive rule chosen on that level's cases
alone, and leaving one mesh out, that per-level rule against the file's one rule for all levels
(rows ``level_rule_*`` and ``adaptive_angular_error_level_mean_left_out``): what a refinement that
knew the noise level, at most what one by the noise reading could, would gain. And per level, the
mean at :data:`jaxdenoise.refinement.ADAPTIVE` (``product_rule_*``), denoise's rule for a network
it was not chosen for.

Writes ``benchmarks/results/NAME.json`` (default NAME: refinement_train).
"""

from __future__ import annotations

import argparse
import itertools
import json
from collections import defaultdict
from pathlib import Path

import numpy as np

from benchmarks.bench_inference_options import SEED, model_and_training_meshes
from benchmarks.common import RESULTS, result_name, write_results
from benchmarks.quality_bars import LEVELS, after_first_stage, model_and_about
from experiments.configs import get_config
from jaxdenoise import facet_graph, mesh, metrics, pipeline, refinement
from jaxdenoise.datasets import CNRDataset, fresh_pairs
from jaxdenoise.training import split_validation

GRID = dict(sigma_spatial=(1.0, 2.0), sigma_range=(0.3, 0.45, 0.6), normal_iterations=(1, 2, 3),
            vertex_iterations=(5, 15))
# GRID chose settings on its edges in every parameter (ADAPTIVE's flat setting: the widest spatial
# Gaussian, the narrowest range, the most iterations of both kinds), so the optimum may lie beyond
# them: the wide grid holds GRID and goes one step past each edge.
GRID_WIDE = dict(sigma_spatial=(1.0, 2.0, 4.0), sigma_range=(0.2, 0.3, 0.45, 0.6, 0.8),
                 normal_iterations=(1, 2, 3, 5), vertex_iterations=(5, 15, 30))


def settings(grid: dict = GRID) -> list[dict | None]:
    """``None`` (no refinement) then every combination of ``grid``."""
    keys = list(grid)
    return [None] + [dict(zip(keys, values)) for values in itertools.product(*(grid[k] for k in keys))]


def label(setting: dict | None) -> str:
    if setting is None:
        return "none"
    return ", ".join(f"{k}={v}" for k, v in setting.items())


def best_single(errors: np.ndarray) -> int:
    """The column of ``errors`` ``[case, setting]`` with the lowest mean."""
    return int(np.argmin(errors.sum(axis=0)))


def best_adaptive(errors: np.ndarray, shares: np.ndarray) -> tuple[float, int, int]:
    """``(threshold, flat, general)``: the rule "setting ``flat`` where a case's share is above the
    threshold, ``general`` elsewhere" with the lowest mean of ``errors`` ``[case, setting]``. The
    thresholds tried lie halfway between neighbouring shares (below the lowest: one setting for
    all); for each, the best setting on either side is chosen separately, so the search is exact."""
    values = np.unique(shares)
    thresholds = np.concatenate([[values[0] - 1.0], (values[1:] + values[:-1]) / 2])
    best = None
    for threshold in thresholds:
        above = shares > threshold
        flat_sums, general_sums = errors[above].sum(axis=0), errors[~above].sum(axis=0)
        flat, general = int(np.argmin(flat_sums)), int(np.argmin(general_sums))
        total = flat_sums[flat] + general_sums[general]
        if best is None or total < best[0] - 1e-12:
            best = (total, float(threshold), flat, general)
    return best[1:]


def adaptive_errors(errors: np.ndarray, shares: np.ndarray, threshold: float, flat: int, general: int) -> np.ndarray:
    """Each case's error under the adaptive rule."""
    return np.where(shares > threshold, errors[:, flat], errors[:, general])


def left_out_means(errors: np.ndarray, shares: np.ndarray, groups: np.ndarray) -> tuple[float, float]:
    """Mean error over all cases of the single best setting and of the adaptive rule, each chosen
    without the group (mesh) of the case it scores: leave-one-group-out."""
    single, adaptive = np.zeros(len(errors)), np.zeros(len(errors))
    for group in np.unique(groups):
        out = groups == group
        single[out] = errors[out, best_single(errors[~out])]
        adaptive[out] = adaptive_errors(errors[out], shares[out], *best_adaptive(errors[~out], shares[~out]))
    return float(single.mean()), float(adaptive.mean())


def level_means(rows: list[dict], meshes=None) -> dict[str, dict[str, float]]:
    """``{level: {"adaptive": mean, "none": mean}}`` over a refinement file's cases (of ``meshes``
    only, where given): each case at the setting the file's adaptive rule gives its flat share,
    and with no refinement."""
    rule = next(r for r in rows if r["metric"] == "adaptive_angular_error_mean")
    shares = {(r["mesh"], r["level"]): r["value"] for r in rows
              if r["metric"] == "flat_share" and (meshes is None or r["mesh"] in meshes)}
    errors = {(r["mesh"], r["level"], r["refinement"]): r["value"] for r in rows if r["metric"] == "angular_error"}
    picked, plain = defaultdict(list), defaultdict(list)
    for (name, level), share in shares.items():
        setting = rule["flat"] if share > rule["threshold"] else rule["general"]
        picked[level].append(errors[name, level, label(setting)])
        plain[level].append(errors[name, level, "none"])
    return {level: {"adaptive": float(np.mean(picked[level])), "none": float(np.mean(plain[level]))}
            for level in sorted(picked)}


def level_rules(rows: list[dict]) -> dict[str, dict]:
    """Whether a refinement that also knows the noise level would pay, on a refinement file's
    cases: per level, the adaptive rule chosen on that level's cases alone (``level_rule``, its
    mean there; ``threshold``, ``flat``, ``general``), and leaving one mesh out, the mean over the
    level's cases of that per-level rule (``level_rule_left_out``) and of the one rule for all
    levels (``adaptive_left_out``), each chosen without the mesh it scores. The level is what the
    benchmark drew, so this is the most a rule by the noise reading could gain."""
    shares = {(r["mesh"], r["level"]): r["value"] for r in rows if r["metric"] == "flat_share"}
    errors, setting_of = defaultdict(dict), {}
    for r in rows:
        if r["metric"] == "angular_error":
            errors[r["mesh"], r["level"]][r["refinement"]] = r["value"]
            setting_of[r["refinement"]] = None if r["refinement"] == "none" else {k: r[k] for k in GRID}
    cases = sorted(shares)
    labels = list(errors[cases[0]])
    table = np.array([[errors[case][name] for name in labels] for case in cases])
    share = np.array([shares[case] for case in cases])
    meshes, levels = np.array([c[0] for c in cases]), np.array([c[1] for c in cases])
    out = {}
    for level in sorted(set(levels)):
        here = levels == level
        threshold, flat, general = best_adaptive(table[here], share[here])
        level_rule = adaptive_errors(table[here], share[here], threshold, flat, general)
        per_level, overall = [], []
        for name in sorted(set(meshes[here])):
            case = here & (meshes == name)
            chosen = here & (meshes != name)
            per_level.append(adaptive_errors(table[case], share[case], *best_adaptive(table[chosen], share[chosen])))
            others = meshes != name
            overall.append(adaptive_errors(table[case], share[case], *best_adaptive(table[others], share[others])))
        # denoise's own rule for a caller's network, which was chosen on another model's outputs:
        # what a route's rule of its own is weighed against where the route uses that one.
        product = adaptive_errors(table[here], share[here], refinement.ADAPTIVE["threshold"],
                                  labels.index(label(refinement.ADAPTIVE["flat"])),
                                  labels.index(label(refinement.ADAPTIVE["general"])))
        out[level] = {"level_rule": float(level_rule.mean()), "threshold": threshold,
                      "product_rule": float(product.mean()),
                      "flat": setting_of[labels[flat]], "general": setting_of[labels[general]],
                      "level_rule_left_out": float(np.concatenate(per_level).mean()),
                      "adaptive_left_out": float(np.concatenate(overall).mean())}
    return out


def held_back(meshes: list[str]) -> list[str]:
    """Which of a refinement file's training meshes the bundled config holds back for validation
    (cad, casting, sheep): the split of their sorted names, which splits as the meshes do."""
    config = get_config("bundled")
    return split_validation(sorted(meshes), config.validation_meshes, config.train.seed)[1]


def by_level_main(names: list[str], out_name: str) -> int:
    rows = []
    for name in names:
        found = json.loads((RESULTS / f"{name}.json").read_text())
        model = found["rows"][0].get("model")
        # The same means over the held-back meshes and over the fitted ones: a model fitted longer
        # on the fitted meshes gains there alone.
        kept = held_back(found["meshes"])
        for part, meshes in (("held_back", set(kept)), ("fit", set(found["meshes"]) - set(kept))):
            for level, means in level_means(found["rows"], meshes).items():
                rows += [{"metric": f"{kind}_angular_error_level_mean", "value": value, "unit": "deg", "file": name,
                          "model": model, "first_stage": found["rows"][0].get("first_stage"), "mesh": part,
                          "meshes": len(meshes), "faces": None, "level": level}
                         for kind, value in means.items()]
                print(f"{name:40s} {level}  {part:9s} adaptive {means['adaptive']:.3f}  none {means['none']:.3f}")
        for level, means in level_means(found["rows"]).items():
            rows += [{"metric": f"{kind}_angular_error_level_mean", "value": value, "unit": "deg", "file": name,
                      "model": model, "first_stage": found["rows"][0].get("first_stage"), "mesh": found.get("split"),
                      "faces": None, "level": level}
                     for kind, value in means.items()]
            print(f"{name:40s} {level}  adaptive {means['adaptive']:.3f}  none {means['none']:.3f}")
        for level, rule in level_rules(found["rows"]).items():
            common = {"unit": "deg", "file": name, "model": model, "first_stage": found["rows"][0].get("first_stage"),
                      "mesh": found.get("split"), "faces": None, "level": level}
            rows += [{"metric": "level_rule_angular_error_level_mean", "value": rule["level_rule"],
                      "threshold": rule["threshold"], "flat": rule["flat"], "general": rule["general"], **common},
                     {"metric": "level_rule_angular_error_level_mean_left_out", "value": rule["level_rule_left_out"],
                      **common},
                     {"metric": "adaptive_angular_error_level_mean_left_out", "value": rule["adaptive_left_out"],
                      **common},
                     {"metric": "product_rule_angular_error_level_mean", "value": rule["product_rule"],
                      "threshold": refinement.ADAPTIVE["threshold"], **common}]
            print(f"{name:40s} {level}  a rule for this level {rule['level_rule']:.3f}, leaving a mesh out "
                  f"{rule['level_rule_left_out']:.3f} against one rule for all {rule['adaptive_left_out']:.3f}; "
                  f"denoise's rule {rule['product_rule']:.3f}")
    path = write_results(out_name, rows, {"files": names})
    print(f"wrote {path}")
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", type=Path, help="a model file or checkpoint (default: the bundled model)")
    parser.add_argument("--first-stage", type=Path, help="a cascade's first stage (model file or checkpoint)")
    parser.add_argument("--split", choices=("train", "validation", "fit"), default="train",
                        help="all the training meshes (default), the 3 held back for validation, or the others")
    parser.add_argument("--levels", nargs="+", choices=LEVELS, default=list(LEVELS),
                        help="only these noise levels (each keeps its own draw): the refinement of one route")
    parser.add_argument("--by-level", type=result_name, nargs="+", metavar="NAME",
                        help="read these refinement files and score them per level; runs nothing")
    parser.add_argument("--grid", choices=("standard", "wide"), default="standard",
                        help="the settings tried: the standard grid (denoise's rules were chosen on it) or the wide "
                             "one, a step past each of its edges")
    parser.add_argument("--name", type=result_name, default="refinement_train")
    args = parser.parse_args(argv)
    if args.by_level:
        if args.model or args.first_stage or args.split != "train" or args.levels != list(LEVELS) \
                or args.grid != "standard":
            parser.error("--by-level reads the files it names and runs no model: leave out --model, --first-stage, "
                         "--split, --levels and --grid")
        missing = [n for n in args.by_level if not (RESULTS / f"{n}.json").is_file()]
        if missing or args.name == "refinement_train":
            parser.error(f"no results file {', '.join(missing)}" if missing else
                         "--by-level writes a file of its own: give --name")
        return by_level_main(args.by_level, args.name)
    if (args.levels != list(LEVELS) or args.grid != "standard") and args.name == "refinement_train":
        parser.error("--levels and --grid choose a refinement some other way: give --name (refinement_train holds "
                     "denoise's, chosen on every level of the standard grid)")
    found = model_and_training_meshes(args.model, args.split)
    if found is None:
        return 0
    params, config, about, root, names = found
    first = None
    if args.first_stage is not None:
        first_params, first_config, first_about = model_and_about(args.first_stage)
        first, about = (first_params, first_config), {**about, "first_stage": first_about["model"]}
    if config.multi_scale or (first is not None and first[1].multi_scale):
        parser.error("a multi-scale network: this benchmark runs the single-scale update of denoise's default")
    dataset = CNRDataset(root / "synthetic", "train")
    options = pipeline.DenoiseOptions(refinement="none")
    chosen_grid = GRID_WIDE if args.grid == "wide" else GRID
    grid = settings(chosen_grid)
    rows = []
    sums = np.zeros((len(grid), 2))
    errors, shares, groups = [], [], []
    for name in names:
        original = dataset.load_original(name)
        index, diagonal = metrics.SurfaceIndex(original), metrics.bounding_box_diagonal(original)
        for level in args.levels:
            noisy = fresh_pairs([(name, original)], level, seed=SEED + LEVELS.index(level), draws=1)[0].noisy
            prepared = mesh.prepare(noisy)
            # A cascade: the second network sees what the first and the update made.
            seen = prepared if first is None else after_first_stage(prepared, first, options)
            updated = pipeline.network_stage(seen, params, config, options).vertices
            g = facet_graph.facet_graph(prepared.faces, kind="extended")
            common = {"mesh": name, "faces": len(original.faces), "level": level, **about}
            share = refinement.flat_share(updated, prepared.faces)
            rows.append({"metric": "flat_share", "value": share, "unit": "fraction", **common})
            line = []
            for k, setting in enumerate(grid):
                vertices = updated if setting is None else refinement.refine(updated, prepared.faces, graph=g, **setting)
                result = prepared.to_trimesh(vertices, np.asarray(noisy.faces))
                angle = metrics.mean_angular_error(result, original)
                distance = float(index.query(np.asarray(result.vertices))[0].mean() / diagonal)
                sums[k] += (angle, distance)
                tag = {"refinement": label(setting), **(setting or {})}
                rows += [{"metric": "angular_error", "value": angle, "unit": "deg", **tag, **common},
                         {"metric": "vertex_distance", "value": distance, "unit": "bbox_diagonal", **tag, **common}]
                line.append(angle)
            best = int(np.argmin(line))
            errors.append(line), shares.append(share), groups.append(name)
            print(f"{name:14s} {level}  flat {share:4.2f}  none {line[0]:5.2f}  best {line[best]:5.2f} "
                  f"({label(grid[best])})", flush=True)
    cases = len(names) * len(args.levels)
    for k, setting in enumerate(grid):
        angle, distance = sums[k] / cases
        tag = {"refinement": label(setting), **(setting or {}), "mesh": args.split, "faces": None, "level": "all",
               "cases": cases, **about}
        rows += [{"metric": "angular_error_mean", "value": float(angle), "unit": "deg", **tag},
                 {"metric": "vertex_distance_mean", "value": float(distance), "unit": "bbox_diagonal", **tag}]
    errors, shares, groups = np.array(errors), np.array(shares), np.array(groups)
    threshold, flat, general = best_adaptive(errors, shares)
    adaptive = adaptive_errors(errors, shares, threshold, flat, general)
    single_out, adaptive_out = left_out_means(errors, shares, groups)
    summary = {"mesh": args.split, "faces": None, "level": "all", "cases": cases, **about}
    rows += [{"metric": "adaptive_angular_error_mean", "value": float(adaptive.mean()), "unit": "deg",
              "threshold": threshold, "flat": grid[flat], "general": grid[general],
              "flat_cases": int((shares > threshold).sum()), **summary},
             {"metric": "single_angular_error_mean_left_out", "value": single_out, "unit": "deg", **summary},
             {"metric": "adaptive_angular_error_mean_left_out", "value": adaptive_out, "unit": "deg", **summary}]
    print(f"adaptive: flat share > {threshold:.3f} ({int((shares > threshold).sum())} cases): {label(grid[flat])}; "
          f"else {label(grid[general])}: {adaptive.mean():.3f}")
    print(f"leave one mesh out: best single setting {single_out:.3f}, adaptive {adaptive_out:.3f}")
    order = np.argsort(sums[:, 0])
    print(f"mean over the {cases} {args.split} cases (angular error deg, vertex distance 1e-3 of the diagonal):")
    for k in order[:8]:
        print(f"  {sums[k, 0] / cases:6.3f}  {sums[k, 1] / cases * 1e3:6.3f}  {label(grid[k])}")
    print(f"  {sums[0, 0] / cases:6.3f}  {sums[0, 1] / cases * 1e3:6.3f}  none")
    path = write_results(args.name, rows, {"grid": chosen_grid, "split": args.split, "meshes": names,
                                           "vertex_iterations_before": options.iterations})
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
