"""The paper's figure 12 for our CPU-sized unregistered runs, all in one table and one plot.

    python -m benchmarks.bench_unregistered_figure12 [--refinement none|bilateral|adaptive] [--name NAME]

``python -m experiments.unregistered`` writes one report per run, and the later runs trained only
the multi-scale variant (restarting from the committed standard model), so no single report
holds every variant. This benchmark denoises the test cases of those runs (the procedural test
shapes and noise draws of the ``unregistered`` configuration) with the committed models of
``experiments/checkpoints/unregistered/``, each followed by the vertex update it was trained
with:

- ``standard``: the angle loss; eq. 6 with the configuration's iterations;
- ``chamfer``: the same model refined through eq. 6 by the Chamfer loss (paper 6.4);
- ``chamfer + multi-scale A-B-C (heads)``: both extensions (6.4-6.5); eq. 9-10 with A, B and C
  iterations from coarsest to finest, with direct (the paper's) or residual coarse heads.

Each model's rows should equal those in the report of the run that trained it
(``benchmarks/results/RUN/results.json``, :data:`VARIANTS`): the rows
``max_relative_difference_to_run`` say how closely the committed files reproduce them.
``--refinement bilateral`` or ``adaptive`` (``denoise``'s default) follows every update with that
refinement (:mod:`jaxdenoise.refinement`, chosen with the bundled single-scale model), to measure
what it does to these models; the runs did not use it, so there are no rows to reproduce then
(``--refinement adaptive --name unregistered_figure12_adaptive``).
Writes ``benchmarks/results/NAME.json`` (default ``unregistered_figure12``: rows per case, then
means), ``.md`` (tables) and ``.svg`` (vertex distance and angular error by noise level).
"""

from __future__ import annotations

import argparse
import json
import sys

from benchmarks.common import REPO, RESULTS, result_name, write_results
from experiments import evaluation, synthetic, unregistered
from experiments.configs import get_config
from jaxdenoise import pipeline, refinement, weights
from jaxdenoise.training import TrainConfig

MODELS = REPO / "experiments" / "checkpoints" / "unregistered"
CONFIG = "unregistered"  # its test cases are those of every run below
# label -> (model file, multi-scale schedule or None for the single-scale update, the run that
# trained it: its report's folder in benchmarks/results, named after the configuration of its day)
VARIANTS = {
    "standard": ("standard.msgpack", None, "unregistered_he"),
    "chamfer": ("chamfer.msgpack", None, "unregistered_he"),
    "chamfer + multi-scale 80-20-20 (direct)": ("chamfer_multiscale_direct.msgpack", (80, 20, 20), "unregistered_he"),
    "chamfer + multi-scale 80-20-20 (residual)": ("chamfer_multiscale_residual.msgpack", (80, 20, 20),
                                                  "unregistered_residual"),
    "chamfer + multi-scale 5-5-60 (residual)": ("chamfer_multiscale_short_5_5_60.msgpack", (5, 5, 60),
                                                "unregistered_short"),
    "chamfer + multi-scale 2-2-60 (residual)": ("chamfer_multiscale_short_2_2_60.msgpack", (2, 2, 60),
                                                "unregistered_short_2_2_60"),
}


def models() -> dict:
    """``{label: (params, training config)}``: what :func:`experiments.unregistered.evaluate` takes."""
    out = {}
    for label, (file, schedule, _) in VARIANTS.items():
        params, network = weights.load_model(MODELS / file)
        if network.multi_scale != (schedule is not None):
            raise ValueError(f"{file}: multi_scale={network.multi_scale}, but the table gives it schedule {schedule}")
        config = TrainConfig(network=network, **({"multiscale_iterations": schedule} if schedule else {}))
        out[label] = (params, config)
    return out


def differences_to_runs(evaluated: list[dict]) -> dict[str, float]:
    """Per variant, the largest relative difference between this run's vertex distances and
    angular errors and those its training run wrote (``RUN/results.json``), case by case."""
    out = {}
    for label, (_, schedule, run) in VARIANTS.items():
        recorded = json.loads((RESULTS / run / "results.json").read_text())["rows"]
        method = "chamfer + multi-scale" if schedule else label
        by_case = {(r["mesh"], r["level"]): r for r in recorded if r["method"] == method}
        out[label] = max(abs(r[metric] - by_case[r["mesh"], r["level"]][metric]) / abs(by_case[r["mesh"], r["level"]][metric])
                         for r in evaluated if r["method"] == label for metric in ("vertex_distance", "angular_error"))
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--refinement", choices=refinement.REFINEMENTS, default="none",
                        help="the step after each update (default: none, as the runs scored; bilateral: "
                             "denoise's default)")
    parser.add_argument("--name", type=result_name, default="unregistered_figure12")
    args = parser.parse_args(argv)
    pipeline.enable_compilation_cache()
    config = get_config(CONFIG)
    _, test = synthetic.load_data(config)
    cases = evaluation.cases_from_meshes(test, config.test_levels, config.train.seed, config.train.noise_kind)
    options = pipeline.DenoiseOptions(iterations=config.vertex_iterations, patch_faces=config.inference_patch_faces,
                                      refinement=args.refinement)  # none: as experiments.unregistered scores
    evaluated = unregistered.evaluate(cases, models(), options)
    summaries, markdown, svg = unregistered.report(evaluated)

    rows = []
    for r in evaluated:
        common = {"mesh": r["mesh"], "faces": r["faces"], "level": r["level"], "category": r["category"],
                  "method": r["method"], "run": VARIANTS.get(r["method"], (None, None, None))[2]}
        rows.append({"metric": "vertex_distance", "value": r["vertex_distance"], "unit": "bbox_diagonal", **common})
        rows.append({"metric": "angular_error", "value": r["angular_error"], "unit": "deg", **common})
    for metric, unit in (("vertex_distance", "bbox_diagonal"), ("angular_error", "deg")):
        for method, value in summaries[metric]["overall"].items():
            rows.append({"metric": metric + "_mean", "value": value, "unit": unit, "mesh": "all", "faces": None,
                         "level": "all", "method": method, "cases": len(cases)})
            print(f"mean {metric:16s} {method:44s} {value * (1e3 if metric == 'vertex_distance' else 1):.3f}")
    for label, difference in (differences_to_runs(evaluated) if args.refinement == "none" else {}).items():
        rows.append({"metric": "max_relative_difference_to_run", "value": difference, "unit": "fraction",
                     "mesh": "all", "faces": None, "method": label, "run": VARIANTS[label][2]})
        print(f"{label:44s} largest relative difference to {VARIANTS[label][2]}/results.json: {difference:.1e}")
    print(f"wrote {write_results(args.name, rows, {'refinement': args.refinement})}")
    (RESULTS / f"{args.name}.md").write_text(markdown)
    (RESULTS / f"{args.name}.svg").write_text(svg)
    return 0


if __name__ == "__main__":
    sys.exit(main())
