"""Writes benchmarks/RESULTS.md from the committed result files, so every quoted number is a row.

    python -m benchmarks.summary
"""

from __future__ import annotations

import json
import sys

import numpy as np

from benchmarks.bench_quality import bars_table
from benchmarks.bench_refinement import label as setting_label
from benchmarks.common import REPO, RESULTS

# (result file, metric, label, target or None): the core pipeline's targets from issue 2.
CORE = [
    ("preprocessing", "preprocessing (prepare, facet graph, Graclus hierarchy, features, padding)", {"carter100K": 1.0, "iron": 2.0}),
    ("forward", "network forward pass, warm", {"carter100K": 3.0}),
    ("forward_first_call", "network forward pass, first call (compile + run)", None),
    ("vertex_update", "60 vertex-update iterations, warm", {"carter100K": 0.5}),
    ("vertex_update_first_call", "60 vertex-update iterations, first call", None),
    ("refinement", "the bilateral refinement after the vertex update (one pass, 15 iterations), warm", None),
    ("refinement_flat_share", "the adaptive refinement's flat share of the updated mesh, warm", None),
    ("refinement_adaptive_flat", "the adaptive refinement's flat setting (three passes, 15 iterations), warm", None),
    ("refinement_adaptive_general", "the adaptive refinement's general setting (one pass, 5 iterations), warm", None),
    ("denoise_warm", "whole `denoise`, warm", None),
    ("denoise_cold_process", "whole `denoise`, first call in a fresh process (compiles)", None),
    ("denoise_peak_rss", "peak resident memory of a process running `denoise` twice", {"iron": 4.0}),
]


def load(name: str) -> dict | None:
    path = RESULTS / f"{name}.json"
    return json.loads(path.read_text()) if path.exists() else None


def header(result: dict) -> str:
    m = result["machine"]
    load_avg = m.get("load_average_1_5_15min")
    extra = f", load average {load_avg[0]} when written" if load_avg else ""
    return (f"`{result['command']}` on {m.get('cpu_model', m.get('processor'))} ({m['cpus']} cores, "
            f"JAX {m['jax']} on {m['jax_backend']}{extra}), {result['date']}")


def core_table(result: dict) -> list[str]:
    rows = result["rows"]
    meshes = list(dict.fromkeys(r["mesh"] for r in rows))
    faces = {r["mesh"]: r["faces"] for r in rows}
    lines = ["| metric | " + " | ".join(f"{m} ({faces[m]:,} faces)" for m in meshes) + " |",
             "|---|" + "---|" * len(meshes)]
    for metric, label, targets in CORE:
        cells = []
        for mesh in meshes:
            found = [r for r in rows if r["mesh"] == mesh and r["metric"] == metric
                     and r.get("patch_faces") in (None, result.get("options", {}).get("patch_faces"))]
            if not found:
                cells.append("")
                continue
            r = found[0]
            cell = f"{r['value']:.2f} {r['unit']}"
            if targets and mesh in targets:
                cell += f" (target <= {targets[mesh]} {r['unit']})"
            cells.append(cell)
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return lines


def options_section(name: str, where: str) -> list[str]:
    """The table of ``bench_inference_options``: mean angular error by frame averaging and
    vertex-update iterations, and the time of a whole ``denoise`` per averaging."""
    options = load(name)
    if not options:
        return []
    out = [f"## Inference options on {where} (`{name}.json`)", "", header(options), "",
           "Mean angular error after the vertex update (degrees), over "
           f"{', '.join(options['meshes'])} at n1-n3; rows: frame averaging (`DenoiseOptions.frame_averaging`; "
           "randomK: the frame and K - 1 random rotations of it), columns: vertex-update iterations.", "",
           "| frame averaging | " + " | ".join(str(i) for i in options["iterations"]) + " | denoise time |",
           "|---|" + "---|" * (len(options["iterations"]) + 1)]
    for setting in options["averaging"]:
        value = {r["iterations"]: r["value"] for r in options["rows"]
                 if r["metric"] == "angular_error_mean" and r["frame_averaging"] == setting}
        timing = next(r for r in options["rows"] if r["metric"] == "denoise_seconds_warm" and r["frame_averaging"] == setting)
        out.append(f"| {setting} | " + " | ".join(f"{value[i]:.3f}" for i in options["iterations"])
                   + f" | {timing['value']:.2f} s ({timing['mesh']}, {timing['faces']:,} faces) |")
    return out + [""]


def refinement_section(name: str = "refinement_train") -> list[str]:
    """The table of ``bench_refinement``: the best settings of the bilateral refinement after the
    vertex update, and none, by mean angular error over the training meshes."""
    result = load(name)
    if not result:
        return []
    means = {r["refinement"]: r for r in result["rows"] if r["metric"] == "angular_error_mean"}
    distances = {r["refinement"]: r["value"] for r in result["rows"] if r["metric"] == "vertex_distance_mean"}
    ranked = sorted(means, key=lambda k: means[k]["value"])
    shown = ranked[:8] + ([] if "none" in ranked[:8] else ["none"])
    cases = means["none"]["cases"]
    out = [f"## Refinement after the vertex update, chosen on the training meshes (`{name}.json`)", "", header(result), "",
           f"Mean over {cases} cases ({len(result['meshes'])} training meshes at n1-n3, one fresh draw each) after "
           f"{result['vertex_iterations_before']} vertex-update iterations and the refinement "
           f"(`DenoiseOptions.refinement`, `jaxdenoise.refinement`); the best {len(ranked[:8])} of "
           f"{len(ranked) - 1} settings, and none.", "",
           "| refinement | angular error (deg) | vertex distance (1e-3 of the diagonal) |", "|---|---|---|"]
    out += [f"| {k} | {means[k]['value']:.3f} | {distances[k] * 1e3:.3f} |" for k in shown]
    rows = {r["metric"]: r for r in result["rows"]}
    adaptive = rows.get("adaptive_angular_error_mean")
    if adaptive:
        out += ["", f"Adaptive (`refinement=\"adaptive\"`): {setting_label(adaptive['flat'])} where the flat share of the "
                f"updated mesh is above {adaptive['threshold']:.3f} ({adaptive['flat_cases']} of {cases} cases), else "
                f"{setting_label(adaptive['general'])}: {adaptive['value']:.3f}. Chosen without the mesh scored (leave one "
                f"mesh out): adaptive {rows['adaptive_angular_error_mean_left_out']['value']:.3f}, the best single "
                f"setting {rows['single_angular_error_mean_left_out']['value']:.3f}. Vertex distance under the "
                f"adaptive rule, from the per-case rows: {adaptive_distance(result['rows'], adaptive) * 1e3:.3f}."]
    return out + [""]


def adaptive_distance(rows: list[dict], adaptive: dict) -> float:
    """Mean vertex distance over the cases of ``bench_refinement`` under its adaptive rule: each
    case's distance at the setting its flat share picks."""
    shares = {(r["mesh"], r["level"]): r["value"] for r in rows if r["metric"] == "flat_share"}
    distances = {(r["mesh"], r["level"], r["refinement"]): r["value"] for r in rows if r["metric"] == "vertex_distance"}
    picked = [distances[case + (setting_label(adaptive["flat"] if share > adaptive["threshold"] else adaptive["general"]),)]
              for case, share in shares.items()]
    return float(np.mean(picked))


def generalisation_section(name: str) -> list[str]:
    generalisation = load(name)
    if not generalisation:
        return []
    sha = generalisation.get("sha256")
    model = generalisation["model"] + (f", SHA-256 {sha[:8]}…" if sha else "")
    out = [f"## Training meshes against new ones (`{name}.json`, {model})", "", header(generalisation), "",
           "Raw-normal error of the model over the best k-pass neighbourhood mean of the noisy normals, "
           "the mean of that ratio per split and category (one fresh draw per mesh and level; "
           "`fit`: trained on, `validation`: held back, `test`: synthetic/test). Equal ratios across "
           "splits mean the model is not overfitting.", "",
           "| split | category | meshes | " + " | ".join(generalisation["levels"]) + " |",
           "|---|---|---|" + "---|" * len(generalisation["levels"])]
    summary = [r for r in generalisation["rows"] if r["metric"] == "ratio_to_best_mean_filter_mean"]
    for split, category in dict.fromkeys((r["split"], r["category"]) for r in summary):
        cells = {r["level"]: r for r in summary if (r["split"], r["category"]) == (split, category)}
        out.append(f"| {split} | {category or 'all'} | {next(iter(cells.values()))['meshes']} | "
                   + " | ".join(f"{cells[lv]['value']:.3f}" for lv in generalisation["levels"]) + " |")
    out.append("")
    return out


def capacity_section(name: str) -> list[str]:
    capacity = load(name)
    if not capacity:
        return []
    blend = f", filter_blend {capacity['filter_blend']}" if capacity.get("filter_blend") else ""
    out = [f"## Fine-tuned on a few training meshes (`{name}.json`{blend})", "", header(capacity), "",
           f"Ratio of the raw-normal error to the best k-pass mean filter's on {', '.join(capacity['meshes'])}, "
           f"before and after {capacity['steps']} more steps on those meshes alone (learning rate "
           f"{capacity['learning_rate']:g}, cosine).", "",
           "| mesh | level | before | after |", "|---|---|---|---|"]
    ratios = {(r["mesh"], r["level"], r["when"]): r["value"] for r in capacity["rows"]
              if r["metric"] == "ratio_to_best_mean_filter"}
    for mesh_name, level in dict.fromkeys((m, lv) for m, lv, _ in ratios):
        out.append(f"| {mesh_name} | {level} | {ratios[mesh_name, level, 'before']:.3f} | {ratios[mesh_name, level, 'after']:.3f} |")
    out.append("")
    return out


def head_refit_section(name: str = "head_refit") -> list[str]:
    refit = load(name)
    if not refit:
        return []
    rows = refit["rows"]
    out = [f"## The level-0 head refitted alone on a frozen U-Net (`{name}.json`)", "", header(refit), "",
           f"{refit['training_rows']:,} cached training rows from {refit['examples']} examples; {refit['steps']} "
           f"steps of {refit['batch']:,} rows, Adam from {refit['learning_rate']:g}, cosine. Validation: the "
           "lineage's held-back meshes and draws, every face (degrees).", "",
           "| head | step | validation | cached training loss |", "|---|---|---|---|"]
    loss = {(r["head"], r["step"]): r["value"] for r in rows if r["metric"] == "training_loss_cached"}
    for r in rows:
        if r["metric"] == "validation_error":
            out.append(f"| {r['head']} | {r['step']} | {r['value']:.3f} | {loss[r['head'], r['step']]:.3f} |")
    out.append("")
    return out


def unregistered_section() -> list[str]:
    """One row per committed ``experiments.unregistered`` run (``unregistered_*/results.json``)
    and method: the figure-12 means over the run's test cases, with what sets the runs apart."""
    folders = sorted(p.parent for p in RESULTS.glob("unregistered_*/results.json"))
    if not folders:
        return []
    out = ["## Learning from unregistered data (paper figure 12)", "",
           "Means over each run's test cases: vertex distance to the clean surface (1e-3 of the bounding-box "
           "diagonal) and angular error (degrees). Each folder's README gives its command; runs that share a "
           "standard model list only the variants they trained. `unregistered_figure12.md` puts the committed "
           "models of these runs side by side (`python -m benchmarks.bench_unregistered_figure12`).", "",
           "| run | method | multi-scale schedule | coarse heads | vertex distance | angular error |",
           "|---|---|---|---|---|---|"]
    for folder in folders:
        result = json.loads((folder / "results.json").read_text())
        train_config = result["config"]["train"]
        schedule = "-".join(map(str, train_config["multiscale_iterations"]))
        heads = train_config["network"].get("coarse_heads", "direct")
        summary = result["summary"]
        for method, distance in summary["vertex_distance"]["overall"].items():
            multi = method.endswith("multi-scale")
            out.append(f"| `{folder.name}` | {method} | {schedule if multi else ''} | {heads if multi else ''} | "
                       f"{1e3 * distance:.2f} | {summary['angular_error']['overall'][method]:.2f} |")
    return out + [""]


def main() -> int:
    out = ["# Benchmark results", "",
           "Generated by `python -m benchmarks.summary` from the JSON files in `benchmarks/results/`;",
           "each file records its machine, date and command. Timings are medians of warm runs.", ""]
    core = load("core")
    if core:
        out += ["## Core pipeline (random weights)", "", header(core), ""] + core_table(core) + [""]
    network = load("network")
    if network:
        out += ["## Network", "", header(network), "",
                "| metric | mesh | faces | value |", "|---|---|---|---|"]
        for r in network["rows"]:
            if r["metric"] != "feast_layer_forward":
                out.append(f"| {r['metric']} | {r['mesh']} | {r['faces']:,} | {r['value']:.3f} {r['unit']} |")
        out += ["", "Per FeaSt layer at 100k faces (seconds, warm), by layout; `auto` is the rule in `feast.pick_layout`:", "",
                "| layer | D -> E | table, aggregate-first | table, transform-first | edge list, aggregate-first | edge list, transform-first |",
                "|---|---|---|---|---|---|"]
        layers = {}
        for r in network["rows"]:
            if r["metric"] == "feast_layer_forward":
                layers.setdefault((r["layer"], r["d_in"], r["d_out"]), {})[r["layout"]] = r["value"]
        for (layer, d_in, d_out), times in layers.items():
            cells = [f"{times.get(k, float('nan')):.3f}" for k in
                     ("aggregate_first", "transform_first", "edges_aggregate_first", "edges_transform_first")]
            out.append(f"| {layer} | {d_in} -> {d_out} | " + " | ".join(cells) + " |")
        out.append("")
    coarsening = load("coarsening")
    if coarsening:
        out += ["## Graclus coarsening: vectorised against the sequential reference", "", header(coarsening), "",
                "| mesh | faces | matched weight, vectorised / sequential | level ratios (vectorised) | hierarchy time vectorised / sequential |",
                "|---|---|---|---|---|"]
        rows = coarsening["rows"]
        for mesh in dict.fromkeys(r["mesh"] for r in rows):
            get = lambda metric, method=None: next(  # noqa: E731
                r["value"] for r in rows if r["mesh"] == mesh and r["metric"] == metric and r.get("method") == method)
            faces = next(r["faces"] for r in rows if r["mesh"] == mesh)
            out.append(
                f"| {mesh} | {faces:,} | {get('matched_weight_ratio_vectorised_over_sequential'):.4f} | "
                f"{get('level1_ratio', 'vectorised'):.3f}, {get('level2_ratio', 'vectorised'):.3f} | "
                f"{get('hierarchy_time', 'vectorised'):.3f} s / {get('hierarchy_time', 'sequential'):.3f} s |")
        out.append("")
    quality = load("quality")
    if quality:
        out += ["## The shipped model against the issue's bars", "", header(quality), "",
                f"Model: {quality['model']}. Per mesh: `benchmarks/results/quality.md`.", ""]
        out += bars_table(quality["rows"]) + [""]
    # The bundled model's stages before it (the one it was trained from, at denoise's 15
    # iterations and the paper's 60; the plain network's last and the two mean-blend stages, at
    # 60), and the models scored but not shipped (two stages after it, two means of its weights
    # with theirs, one stage beside it).
    titles = {"quality_without_refinement": "The bundled model without the refinement (the paper's pipeline)",
              "quality_bilateral": "The bundled model with the single-setting bilateral refinement (the default before the adaptive one)",
              "quality_he_blend3": "The stage it was trained from, bundled before it, at 15 iterations,",
              "quality_60_iterations": "The same stage (`he_blend3`) with the paper's 60 vertex-update iterations",
              "quality_he_blend4": "Another stage from `he_blend3`, not shipped (60 iterations),",
              "quality_he_signs2": "The stage after it (`he_signs2`), not shipped,",
              "quality_he_signs3": "The stage after that (`he_signs3`), not shipped,",
              "quality_he_signs_soup": "The mean of the weights of `he_signs`, `he_signs2` and `he_signs3`, not shipped,",
              "quality_he_signs_soup2": "The mean of the weights of `he_signs` and `he_signs2`, not shipped,"}
    for name in ("quality_without_refinement", "quality_bilateral", "quality_he_signs2", "quality_he_signs3", "quality_he_signs_soup", "quality_he_signs_soup2", "quality_he_blend3", "quality_60_iterations", "quality_he_long4", "quality_he_blend",
                 "quality_he_blend2", "quality_he_blend4"):
        candidate = load(name)
        if candidate:
            which = titles.get(name, "An earlier stage of the shipped model (60 iterations)")
            out += [f"## {which} against the same bars (`{name}.json`)", "", header(candidate), "",
                    f"Model: {candidate['model']}. Per mesh: `benchmarks/results/{name}.md`.", ""]
            out += bars_table(candidate["rows"]) + [""]
    out += options_section("inference_options", "the held-back training meshes")
    out += options_section("inference_options_train", "all the training meshes (where denoise's defaults were chosen)")
    out += refinement_section()
    scans = load("scans")
    if scans:
        out += ["## Scans (no ground truth)", "", header(scans), "",
                "Roughness: mean angle between the normals of faces sharing an edge (degrees).", "",
                "| scan | faces | input | jaxdenoise | bilateral | picture |", "|---|---|---|---|---|---|"]
        for mesh in dict.fromkeys(r["mesh"] for r in scans["rows"]):
            rough = {r["method"]: r["value"] for r in scans["rows"] if r["mesh"] == mesh and r["metric"] == "roughness"}
            row = next(r for r in scans["rows"] if r["mesh"] == mesh)
            out.append(f"| {mesh} | {row['faces']:,} | {rough['input']:.2f} | {rough['jaxdenoise']:.2f} | "
                       f"{rough['bilateral']:.2f} | `{row['picture']}` |")
        out.append("")
    rotation = load("rotation_fit")
    if rotation:
        out += ["## Fitting one example with and without rotations", "", header(rotation), "",
                "| setting | steps | final mean angle (deg) | near sharp edges | away from them |", "|---|---|---|---|---|"]
        for setting in dict.fromkeys(r["setting"] for r in rotation["rows"]):
            value = {r["metric"]: r for r in rotation["rows"] if r["setting"] == setting}
            out.append(f"| {setting} | {value['final_angular_error_raw_normals']['steps']} | "
                       f"{value['final_angular_error_raw_normals']['value']:.2f} | "
                       f"{value['final_error_near_sharp_edges']['value']:.2f} | "
                       f"{value['final_error_away_from_sharp_edges']['value']:.2f} |")
        out.append("")
    clean = load("clean_input")
    if clean:
        out += ["## What the models do to clean meshes", "", header(clean), "",
                "Mean angle (degrees) of the raw normals against the mesh's own, given the clean mesh and one "
                "n1 draw; `creases`: faces with a neighbour whose clean normal is over 20 degrees away.", "",
                "| model | mesh | faces near creases | clean: all | clean: creases | clean: away | n1: all | "
                "n1: creases | n1: away |", "|---|---|---|---|---|---|---|---|---|"]
        for model in dict.fromkeys(r["model"] for r in clean["rows"]):
            for mesh in dict.fromkeys(r["mesh"] for r in clean["rows"] if r["model"] == model):
                value = {r["metric"].replace("angular_error_raw_normals_", ""): r for r in clean["rows"]
                         if r["model"] == model and r["mesh"] == mesh}
                cells = [f"{value[k]['value']:.2f}" for k in ("clean_input", "clean_input_near_creases",
                         "clean_input_away_from_creases", "n1", "n1_near_creases", "n1_away_from_creases")]
                out.append(f"| {model} | {mesh} | {value['n1']['near_crease_share']:.1%} | " + " | ".join(cells) + " |")
        out.append("")
    assignment = load("assignment")
    if assignment:
        out += ["## How much the first FeaSt layer uses its assignment", "", header(assignment), "",
                "| model | mean largest q (uniform 0.111) | edges with largest q > 0.5 | logit std over m | u std |",
                "|---|---|---|---|---|"]
        for model in dict.fromkeys(r["model"] for r in assignment["rows"]):
            value = {r["metric"]: r["value"] for r in assignment["rows"] if r["model"] == model}
            out.append(f"| {model} | {value['assignment_max_q_mean']:.3f} | "
                       f"{value['assignment_edges_max_q_above_half']:.1%} | "
                       f"{value['assignment_logit_std_over_m']:.3f} | {value['assignment_u_std']:.3f} |")
        out.append("")
    mean_filter = load("mean_filter")
    if mean_filter:
        out += ["## The models against plain neighbourhood means", "", header(mean_filter), "",
                "Raw-normal error (degrees) of each model and of the best k-pass neighbourhood mean of the noisy "
                "normals (k chosen per case with the ground truth), and the mean angle between the two.", "",
                "| model | cases | model | best mean filter | model to filter | model, near creases | filter, near creases |",
                "|---|---|---|---|---|---|---|"]
        rows = mean_filter["rows"]
        cases = list(dict.fromkeys((r["mesh"], r["level"]) for r in rows))
        best = {}
        for case in cases:
            by_k = {r["passes"]: r["value"] for r in rows if (r["mesh"], r["level"]) == case
                    and r["metric"] == "angular_error_mean_filter"}
            k = min(by_k, key=by_k.get)
            near = next(r["value"] for r in rows if (r["mesh"], r["level"]) == case and r.get("passes") == k
                        and r["metric"] == "angular_error_mean_filter_near_creases")
            best[case] = (by_k[k], near)
        for model in dict.fromkeys(r["model"] for r in rows if "model" in r):
            get = lambda metric: [r["value"] for r in rows if r.get("model") == model and r["metric"] == metric]  # noqa: E731
            out.append(f"| {model} | {len(cases)} | {np.mean(get('angular_error_raw_normals')):.2f} | "
                       f"{np.mean([b[0] for b in best.values()]):.2f} | {np.mean(get('angle_to_best_mean_filter')):.2f} | "
                       f"{np.mean(get('angular_error_raw_normals_near_creases')):.2f} | "
                       f"{np.mean([b[1] for b in best.values()]):.2f} |")
        out.append("")
    for name in ("generalisation", "generalisation_he_blend3", "generalisation_he_long4", "generalisation_he_blend"):
        out += generalisation_section(name)
    for name in ("fit_capacity", "fit_capacity_blend4"):
        out += capacity_section(name)
    out += head_refit_section()
    signal = load("signal")
    if signal:
        layered = [r for r in signal["rows"] if "layer" in r]
        out += ["## Signal and gradient by layer", "", header(signal), "",
                "Output RMS of each convolution / RMS of its weights' gradient relative to the first layer's.", "",
                "| network | " + " | ".join(dict.fromkeys(r["layer"] for r in layered)) + " |",
                "|---|" + "---|" * len(dict.fromkeys(r["layer"] for r in layered))]
        for model in dict.fromkeys(r["model"] for r in layered):
            cells = []
            for layer in dict.fromkeys(r["layer"] for r in layered):
                value = {r["metric"]: r["value"] for r in layered if r["model"] == model and r["layer"] == layer}
                cells.append(f"{value['output_rms']:.1e} / {value['weight_gradient_rms_relative_to_down0']:.0e}")
            out.append(f"| {model} | " + " | ".join(cells) + " |")
        whole = [r for r in signal["rows"] if r["metric"] == "angular_error_raw_normals_whole"]
        if whole:
            meshes = list(dict.fromkeys(r["mesh"] for r in whole))  # each once, several models per mesh
            out += ["", "Raw-normal error at n1 (degrees) of the whole model / with the coarse path cut (`up0` zeroed):", "",
                    "| model | " + " | ".join(meshes) + " |", "|---|" + "---|" * len(meshes)]
            cut = {(r["model"], r["mesh"]): r["value"] for r in signal["rows"]
                   if r["metric"] == "angular_error_raw_normals_cut"}
            for model in dict.fromkeys(r["model"] for r in whole):
                out.append(f"| {model} | " + " | ".join(f"{r['value']:.2f} / {cut[(model, r['mesh'])]:.2f}"
                                                      for r in whole if r["model"] == model) + " |")
        out.append("")
    for name in ("head_normal_vs_stage2", "sharp_vs_stage2", "assignment_spread_vs_paper", "assignment_ti_vs_paper",
                 "local_frame_vs_paper", "bilateral_local_vs_local_frame", "he_init_vs_paper", "he_cosine_vs_he_init",
                 "he_local_frame_vs_he_init", "he_local_frame2_vs_he_local_frame", "he_local_frame2_vs_he_init"):
        paired = load(name)
        if not paired:
            continue
        out += [f"## Paired runs: `{paired['run']}` against `{paired['baseline']}`", "", header(paired), ""]
        if paired.get("note"):
            out += [paired["note"], ""]
        out += ["| steps | run loss | baseline loss | paired difference (deg) |", "|---|---|---|---|"]
        for r in paired["rows"]:
            if r["metric"] == "training_loss_paired_difference":
                out.append(f"| {r['first_step']}-{r['last_step']} | {r['run_loss']:.3f} | {r['baseline_loss']:.3f} | "
                           f"{r['value']:+.3f} +- {r['standard_error']:.3f} |")
        for label in ("run", "baseline"):
            steps = [f"{r['step']}: {r['value']:.2f}" for r in paired["rows"] if r["metric"] == f"validation_{label}"]
            out += ["", f"Validation of the {label} by step: " + ", ".join(steps) + "."]
        out.append("")
    step = load("unregistered_step")
    if step:
        out += ["## One unregistered-loss training step at 20k faces", "", header(step), "",
                "| method | step (s) | first call (s) | peak RSS (GiB) | update error with clean normals (1e-3 diag) |",
                "|---|---|---|---|---|"]
        for method in dict.fromkeys(r["method"] for r in step["rows"]):
            get = lambda metric: next((r["value"] for r in step["rows"]  # noqa: E731
                                       if r["method"] == method and r["metric"] == metric), float("nan"))
            out.append(f"| {method} | {get('step_s'):.2f} | {get('first_call_s'):.1f} | {get('peak_rss_gib'):.2f} | "
                       f"{1e3 * get('update_error_clean_normals'):.3f} |")
        out.append("")
    out += unregistered_section()
    multiscale = [(name, load(name)) for name in ("multiscale_pooled", "multiscale_pooled_clean",
                                                   "multiscale_pooled_clean_procedural", "multiscale_pooled_clean_smooth",
                                                   "multiscale_pooled_smooth", "multiscale_start", "multiscale_pooled_train",
                                                   "multiscale_pooled_smooth_train", "multiscale_pooled_clean_smooth_train")]
    if any(result for _, result in multiscale):
        out += ["## Multi-scale against single-scale vertex updating", "",
                "Mean vertex distance to the clean surface (1e-3 of the bounding-box diagonal) / mean angular error "
                "(degrees) over each file's cases, by update and normals.", ""]
        for name, result in multiscale:
            if not result:
                continue
            rows = result["rows"]
            out += [header(result), "", "| file | cases | method | vertex distance | angular error |", "|---|---|---|---|---|"]
            for method in dict.fromkeys(r["method"] for r in rows):
                get = lambda metric: [r["value"] for r in rows if r["method"] == method and r["metric"] == metric]  # noqa: E731
                out.append(f"| `{name}` | {len(get('vertex_distance'))} | {method} | "
                           f"{1e3 * np.mean(get('vertex_distance')):.3f} | {np.mean(get('angular_error')):.2f} |")
            out.append("")
    curve = load("learning_curve")
    if curve:
        steps = [f"{r['step']} ({r['stage']}): {r['value']:.2f}" for r in curve["rows"] if r["metric"] == "validation"]
        out += ["## Learning curve of the bundled model's stages", "", header(curve), "",
                "Validation (degrees) by cumulative step: " + ", ".join(steps) + ". Plot: `learning_curve.svg`.", ""]
    for name, title in (("vertex_update", "Vertex update"), ("train", "Training step"), ("baselines", "Baselines"),
                        ("multiscale_toy", "Multi-scale vertex update, figure 7 toy"),
                        ("checkpoint", "The paper run's checkpoint on the real pairs")):
        result = load(name)
        if result:
            out += [f"## {title}", "", header(result), "", f"See `benchmarks/results/{name}.json`"
                    + (" and `baselines.md`." if name == "baselines" else "."), ""]
    (REPO / "benchmarks" / "RESULTS.md").write_text("\n".join(out))
    print(f"wrote {REPO / 'benchmarks' / 'RESULTS.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
