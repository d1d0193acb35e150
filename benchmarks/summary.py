"""Writes benchmarks/RESULTS.md from the committed result files: one short section per product
benchmark, naming the command that wrote each file and the machine and date it records, so every
number quoted there is a row of a file.

    python -m benchmarks.summary
"""

from __future__ import annotations

import json
import sys
from collections import defaultdict

import numpy as np

from benchmarks.bench_refinement import label as setting_label
from benchmarks.common import REPO, RESULTS
from benchmarks.quality_bars import LEVELS
from experiments.evaluation import bars_table
from jaxdenoise import routing, weights
from jaxdenoise.options import FRAME_AVERAGING

OUT = REPO / "benchmarks" / "RESULTS.md"

# (metric, label, {mesh: target} or None): the core pipeline's rows, with issue 2's targets.
CORE = [
    ("preprocessing", "preprocessing (prepare, facet graph, Graclus hierarchy, features, padding)",
     {"carter100K": 1.0, "iron": 2.0}),
    ("forward", "network forward pass, warm", {"carter100K": 3.0}),
    ("forward_first_call", "network forward pass, first call (compile + run)", None),
    ("vertex_update", "vertex update (the paper's 60 iterations), warm", {"carter100K": 0.5}),
    ("refinement", "bilateral refinement (`refinement.REFINEMENT`), warm", None),
    ("refinement_adaptive_flat", "adaptive refinement, flat setting, warm", None),
    ("refinement_adaptive_general", "adaptive refinement, general setting, warm", None),
    ("denoise_warm", "whole `denoise`, warm", None),
    ("denoise_cold_process", "whole `denoise`, first call in a fresh process", None),
    ("denoise_peak_rss", "peak memory of a process running `denoise` twice", {"iron": 4.0}),
]


def load(name: str) -> dict | None:
    path = RESULTS / f"{name}.json"
    return json.loads(path.read_text()) if path.exists() else None


def header(result: dict) -> str:
    """The command that wrote a results file, and the machine and date it records."""
    m = result["machine"]
    load_avg = m.get("load_average_1_5_15min")
    extra = f", load average {load_avg[0]} when written" if load_avg else ""
    return (f"`{result['command']}` on {m.get('cpu_model', m.get('processor'))} ({m['cpus']} cores, "
            f"JAX {m['jax']} on {m['jax_backend']}{extra}), {result['date']}")


def section(title: str, name: str, result: dict, what: str) -> list[str]:
    return [f"## {title} (`{name}.json`)", "", header(result), "", what, ""]


def table(head: list[str], rows: list[list]) -> list[str]:
    # A "|" inside a cell (|n_i - n_j| in an arm's description) would end the cell: escaped.
    cell = lambda c: str(c).replace("|", "\\|")  # noqa: E731
    return (["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
            + ["| " + " | ".join(cell(c) for c in row) + " |" for row in rows] + [""])


def pick(rows: list[dict], **match) -> list[dict]:
    return [r for r in rows if all(r.get(k) == v for k, v in match.items())]


def value(rows: list[dict], **match) -> float:
    found = pick(rows, **match)
    return found[0]["value"] if found else float("nan")


def core_section() -> list[str]:
    result = load("core")
    if not result:
        return []
    rows = [r for r in result["rows"] if r.get("faces")]  # whole-process rows of no mesh are the CLI's
    meshes = list(dict.fromkeys(r["mesh"] for r in rows))
    faces = {r["mesh"]: r["faces"] for r in rows}
    default_patches = result.get("options", {}).get("patch_faces")
    body = []
    for metric, label, targets in CORE:
        cells = []
        for mesh in meshes:
            found = [r for r in pick(rows, mesh=mesh, metric=metric) if r.get("patch_faces") in (None, default_patches)]
            cell = f"{found[0]['value']:.2f} {found[0]['unit']}" if found else ""
            if found and targets and mesh in targets:
                cell += f" (target <= {targets[mesh]} {found[0]['unit']})"
            cells.append(cell)
        body.append([label] + cells)
    return section("Core pipeline, random weights", "core", result,
                   "Medians of warm runs, with `denoise`'s default options.") + table(
        ["step"] + [f"{m} ({faces[m]:,} faces)" for m in meshes], body)


def network_section() -> list[str]:
    result = load("network")
    if not result:
        return []
    rows = result["rows"]
    meshes = list(dict.fromkeys(r["mesh"] for r in pick(rows, metric="forward_warm")))
    body = [[f"{m} ({pick(rows, mesh=m)[0]['faces']:,})",
             f"{value(rows, mesh=m, metric='forward_warm'):.2f}",
             f"{value(rows, mesh=m, metric='forward_speedup_table_vs_edge_list'):.2f}x",
             f"{value(rows, mesh=m, metric='forward_compile_cold'):.2f}",
             f"{value(rows, mesh=m, metric='forward_compile_persistent_cache'):.2f}",
             f"{value(rows, mesh=m, metric='peak_rss_after_forward'):.2f}"] for m in meshes]
    out = section("FeaSt U-Net forward and backward", "network", result,
                  "Random weights; seconds, warm unless said; per-layer layout rows in the file.") + table(
        ["mesh (faces)", "forward", "neighbour table vs edge list", "compile", "compile, persistent cache",
         "peak RSS (GiB)"], body)
    grad = pick(rows, metric="value_and_grad_warm")
    if grad:
        out[-1:] = ["", f"Gradient of the angle loss on {grad[0]['sampled']:,} sampled faces of {grad[0]['mesh']}: "
                    f"{grad[0]['value']:.2f} s warm.", ""]
    return out


def vertex_update_section() -> list[str]:
    result = load("vertex_update")
    if not result:
        return []
    rows = result["rows"]
    meshes = list(dict.fromkeys(r["mesh"] for r in pick(rows, metric="update_vertices")))
    body = [[m, f"{pick(rows, mesh=m)[0]['faces']:,}", f"{value(rows, mesh=m, metric='update_vertices'):.3f}",
             f"{value(rows, mesh=m, metric='update_vertices_first_call'):.2f}",
             f"{value(rows, mesh=m, metric='grad_remat'):.2f}"] for m in meshes]
    iterations = pick(rows, metric="update_vertices")[0]["iterations"]
    return section("Vertex update", "vertex_update", result,
                   f"{iterations} iterations of eq. 6; seconds.") + table(
        ["mesh", "faces", "warm", "first call", "gradient (recomputed steps), warm"], body)


def coarsening_section() -> list[str]:
    result = load("coarsening")
    if not result:
        return []
    rows = result["rows"]
    body = []
    for mesh in dict.fromkeys(r["mesh"] for r in rows):
        body.append([mesh, f"{pick(rows, mesh=mesh)[0]['faces']:,}",
                     f"{value(rows, mesh=mesh, metric='matched_weight_ratio_vectorised_over_sequential'):.3f}",
                     f"{value(rows, mesh=mesh, metric='level1_ratio', method='vectorised'):.2f}, "
                     f"{value(rows, mesh=mesh, metric='level2_ratio', method='vectorised'):.2f}",
                     f"{value(rows, mesh=mesh, metric='hierarchy_time', method='vectorised'):.3f} / "
                     f"{value(rows, mesh=mesh, metric='hierarchy_time', method='sequential'):.3f}"])
    return section("Graclus coarsening, vectorised against the sequential reference", "coarsening", result,
                   "Matched weight of the first step (eq. 3-4), node ratio per level, and the time of the "
                   "three-level hierarchy (seconds).") + table(
        ["mesh", "faces", "matched weight, vectorised / sequential", "level ratios", "hierarchy time"], body)


def train_section() -> list[str]:
    result = load("train")
    if not result:
        return []
    rows = result["rows"]
    body = []
    for r in pick(rows, metric="train_step_warm"):
        at = dict(faces=r["faces"], sampled_faces=r["sampled_faces"])
        body.append([f"{r['faces']:,}", f"{r['sampled_faces']:,}", f"{r['value']:.2f}",
                     f"{value(rows, metric='train_steps_per_second', **at):.2f}",
                     f"{value(rows, metric='train_step_first', **at):.1f}",
                     f"{value(rows, metric='example_preparation', **at):.2f}"])
    mesh = rows[0]["mesh"] if rows else ""
    return section("Training step", "train", result,
                   f"Patches of {mesh}; one step is forward, backward and the Adam update; seconds.") + table(
        ["patch faces", "sampled faces", "warm step", "steps/s", "first step", "example preparation"], body)


def baselines_section() -> list[str]:
    result = load("baselines")
    if not result:
        return []
    per_mesh = defaultdict(list)
    for r in pick(result["rows"], metric="angular_error"):
        key = (r["level"], r["baseline"]) if r["source"] == "fresh" else (f"{r['mesh']}_{r['level']}", r["baseline"])
        per_mesh[key + (r["mesh"],)].append(r["value"])
    means = defaultdict(list)
    for (column, baseline, _), values in per_mesh.items():
        means[(column, baseline)].append(np.mean(values))
    baselines = list(dict.fromkeys(b for _, b in means))
    columns = list(LEVELS) + sorted({c for c, _ in means} - set(LEVELS))
    body = [[b + (" *" if b in result.get("unreliable", {}) else "")]
            + [f"{np.mean(means[c, b]):.2f}" if (c, b) in means else "-" for c in columns] for b in baselines]
    return section("Classic baselines at their tuned parameters", "baselines", result,
                   "Mean angular error (degrees) over the synthetic test meshes on fresh noise "
                   f"({result.get('draws')} draws), and on the real noisy pairs; tuned on training meshes. "
                   "`*`: a lower bound (see `baselines.md`, which has every mesh and the tuned parameters).") + table(
        ["baseline"] + columns, body)


def quality_section() -> list[str]:
    out = []
    for name, title, model in (("quality", "The bundled model against the quality bars", "default"),
                               ("quality_without_refinement", "The same without the refinement (the paper's pipeline)",
                                "default"),
                               ("quality_scan_model", "The bundled scan model (`--model scan`) on the same bars", "scan"),
                               ("quality_scans_control", "Its control: the same 600 steps without the scans", None),
                               ("quality_scans_control_without_refinement", "The control without the refinement",
                                None),
                               ("quality_continue1200", "The control's stage at 1,200 steps", None),
                               ("quality_stage_clean", "The control's stage with a sixth of the examples clean",
                                None),
                               ("quality_stage_clean_tuned", "The same with the adaptive refinement chosen for it",
                                None),
                               ("quality_stage_clean_without_refinement", "The same without the refinement", None),
                               ("quality_winner", "The crease winner's long run, once", None),
                               ("quality_winner_x2", "The crease winner's long run, run twice (network and vertex "
                                                     "update, then the network again)", None),
                               ("quality_winner_x2_without_refinement", "The same without the refinement", None),
                               ("quality_control_x2", "Its control, run twice", None),
                               ("quality_channel_x2", "The control with the noise channel, run twice", None),
                               ("quality_channel", "The control with the noise channel, once", None),
                               ("quality_channel_tuned", "The same with the adaptive refinement chosen for it",
                                None),
                               ("quality_channel_without_refinement",
                                "The control with the noise channel, once, without the refinement", None),
                               ("quality_bundled_then_cascade", "The bundled model's cascade (the bundled model, the "
                                                                "vertex update, then the cascade's second network)",
                                None),
                               ("quality_bundled_then_cascade_tuned",
                                "The same with the adaptive refinement chosen for it", None),
                               ("quality_bundled_then_cascade_without_refinement", "The same without the refinement",
                                None),
                               ("quality_low_big", "The low route's candidate (the channel network's long run on "
                                                   "20,000-face patches), once, on every case", None),
                               ("quality_low_big_without_refinement", "The same without the refinement", None)):
        result = load(name)
        if not result:
            continue
        sha = result.get("sha256", "")
        if isinstance(sha, dict):  # the routed default: every route's file
            now = "the files bundled now" if sha == routing.hashes() else "not the files bundled now"
            hashed = "SHA-256 of each route's file in the results file"
        else:
            bundled = (model is not None and weights.bundled_bytes(model) is not None
                       and sha == weights.sha256(model=model))
            now = "the file bundled now" if bundled else "not the file bundled now"
            hashed = f"SHA-256 {sha[:12]}"
        out += section(title, name, result,
                       f"Model: {result['model']} ({hashed}, {now})"
                       + (f", behind the first stage {result['first_stage']['model']}" if result.get("first_stage") else "")
                       + "; "
                       f"{result.get('iterations')} vertex-update iterations, frame averaging "
                       f"{result.get('frame_averaging')}, refinement {result.get('refinement')}. "
                       f"Per mesh: `{name}.md`.") + bars_table(result["rows"]) + [""]
    return out


def options_section() -> list[str]:
    out = []
    for name, where in (("inference_options", "the held-back training meshes"),
                        ("inference_options_train", "all the training meshes (where denoise's iterations were chosen)")):
        result = load(name)
        if not result:
            continue
        rows = result["rows"]
        body = []
        # Only the settings denoise still has (earlier files also hold retired ones).
        settings = [a for a in result["averaging"] if a in FRAME_AVERAGING]
        retired = [a for a in result["averaging"] if a not in FRAME_AVERAGING]
        for setting in settings:
            errors = {r["iterations"]: r["value"] for r in pick(rows, metric="angular_error_mean", frame_averaging=setting)}
            timing = pick(rows, metric="denoise_seconds_warm", frame_averaging=setting)
            body.append([setting] + [f"{errors[i]:.2f}" for i in result["iterations"]]
                        + [f"{timing[0]['value']:.1f} s" if timing else ""])
        out += section(f"Inference options on {where}", name, result,
                       f"Mean angular error (degrees) after the vertex update, over {len(result['meshes'])} meshes "
                       "at n1-n3, no refinement; rows: `DenoiseOptions.frame_averaging`, columns: vertex-update "
                       "iterations, and the warm time of a whole `denoise` on the largest mesh."
                       + (f" The file also holds settings `denoise` no longer has: {', '.join(retired)}." if retired else ""))
        out += table(
            ["frame averaging"] + [str(i) for i in result["iterations"]] + ["denoise"], body)
    return out


def adaptive_distance(rows: list[dict], adaptive: dict) -> float:
    """Mean vertex distance over the cases of ``bench_refinement`` under its adaptive rule: each
    case's distance at the setting its flat share picks."""
    shares = {(r["mesh"], r["level"]): r["value"] for r in rows if r["metric"] == "flat_share"}
    distances = {(r["mesh"], r["level"], r["refinement"]): r["value"] for r in rows if r["metric"] == "vertex_distance"}
    picked = [distances[case + (setting_label(adaptive["flat"] if share > adaptive["threshold"] else adaptive["general"]),)]
              for case, share in shares.items()]
    return float(np.mean(picked))


def refinement_section(name: str = "refinement_train", shown: int = 5,
                       title: str = "Refinement after the vertex update, chosen on the training meshes",
                       adaptive_is: str = "`denoise`'s default") -> list[str]:
    result = load(name)
    if not result:
        return []
    rows = result["rows"]
    means = {r["refinement"]: r for r in pick(rows, metric="angular_error_mean")}
    distances = {r["refinement"]: r["value"] for r in pick(rows, metric="vertex_distance_mean")}
    ranked = sorted(means, key=lambda k: means[k]["value"])
    listed = ranked[:shown] + ([] if "none" in ranked[:shown] else ["none"])
    cases = means["none"]["cases"]
    out = section(title, name, result,
                  f"Mean over {cases} cases ({len(result['meshes'])} training meshes at n1-n3) after "
                  f"{result['vertex_iterations_before']} vertex-update iterations; the best {shown} of "
                  f"{len(ranked) - 1} settings, and none.") + table(
        ["refinement", "angular error (deg)", "vertex distance (1e-3 diagonal)"],
        [[k, f"{means[k]['value']:.3f}", f"{distances[k] * 1e3:.3f}"] for k in listed])
    adaptive = pick(rows, metric="adaptive_angular_error_mean")
    if adaptive:
        a = adaptive[0]
        out[-1:] = ["", f"Adaptive ({adaptive_is}): {setting_label(a['flat'])} above a flat share of "
                    f"{a['threshold']:.3f} ({a['flat_cases']} of {cases} cases), else {setting_label(a['general'])}: "
                    f"{a['value']:.3f} deg, vertex distance {adaptive_distance(rows, a) * 1e3:.3f}. Chosen without "
                    f"the mesh scored: adaptive {value(rows, metric='adaptive_angular_error_mean_left_out'):.3f}, "
                    f"best single setting {value(rows, metric='single_angular_error_mean_left_out'):.3f}.", ""]
    return out


def refinement_by_level_section(name: str = "refinement_by_level",
                                title: str = "The refinements chosen on the training meshes, by level") -> list[str]:
    result = load(name)
    if not result:
        return []
    rows = result["rows"]
    levels = list(dict.fromkeys(r["level"] for r in rows))
    body = [[f"`{name}`"] + [f"{value(rows, metric=f'{kind}_angular_error_level_mean', file=name, level=level, mesh='train'):.3f}"
                             for kind in ("adaptive", "none") for level in levels] for name in result["files"]]
    out = section(title, name, result,
                  "Each file's cases (the training meshes, one draw per level) at the adaptive rule that file "
                  "chose, and with no refinement; mean angular error (degrees).") + table(
        ["file"] + [f"{kind} {level}" for kind in ("adaptive", "none") for level in levels], body)
    if any(r["mesh"] == "held_back" for r in rows):
        parts = [[f"`{name}`"] + [f"{value(rows, metric=f'{kind}_angular_error_level_mean', file=name, level=level, mesh=part):.3f}"
                                  for part in ("held_back", "fit") for kind in ("adaptive", "none")]
                 for name in result["files"] for level in levels
                 if pick(rows, file=name, level=level, mesh="held_back")]
        labels = [f"`{name}` {level}" for name in result["files"] for level in levels
                  if pick(rows, file=name, level=level, mesh="held_back")]
        out += ["", "The same over the three meshes held back from training (cad, casting, sheep) and over the 21 "
                "fitted ones: a model fitted longer on the fitted meshes gains there alone.", ""] + table(
            ["file, level", "held back, adaptive", "held back, none", "fitted, adaptive", "fitted, none"],
            [[label] + row[1:] for label, row in zip(labels, parts)])
    if not any(r["metric"] == "level_rule_angular_error_level_mean_left_out" for r in rows):
        return out
    left_out = [[f"`{name}`"] + [f"{value(rows, metric=metric, file=name, level=level):.3f}"
                                 for level in levels for metric in ("adaptive_angular_error_level_mean_left_out",
                                                                    "level_rule_angular_error_level_mean_left_out")]
                for name in result["files"]]
    return out + ["", "Chosen without the mesh scored (leave one mesh out): one rule for all levels against a rule "
                  "chosen on that level's cases alone, what a refinement that knew the noise level would gain.",
                  ""] + table(["file"] + [f"{kind} {level}" for level in levels for kind in ("one rule", "per level")],
                              left_out)


def refinement_by_route_section() -> list[str]:
    result = load("refinement_by_route")
    if not result:
        return []
    rows = pick(result["rows"], mesh="train")
    body = []
    for name in result["files"]:
        level = next(r["level"] for r in rows if r["file"] == name and r["metric"].startswith("level_rule"))
        rule = pick(rows, file=name, level=level, metric="level_rule_angular_error_level_mean")[0]
        body.append([f"`{name}`", level, f"{rule['value']:.3f}",
                     f"{value(rows, file=name, level=level, metric='level_rule_angular_error_level_mean_left_out'):.3f}",
                     f"{value(rows, file=name, level=level, metric='product_rule_angular_error_level_mean'):.3f}",
                     f"{rule['threshold']:.3f}"])
    return section("Each route's refinement, chosen on its own level's training cases", "refinement_by_route", result,
                   "A route's networks on the training meshes at the level whose readings take that route there; "
                   "mean angular error (degrees) of the rule chosen on those cases, of the same choice made "
                   "without the mesh scored, and of denoise's rule (`refinement.ADAPTIVE`, chosen on the "
                   "bundled model's outputs).") + table(
        ["file", "level", "own rule", "own rule, mesh left out", "denoise's rule", "own threshold"], body)


def candidate_refinement_section() -> list[str]:
    out = [] + refinement_by_level_section() + refinement_by_route_section() + refinement_by_level_section(
        "refinement_by_level_n3_cascades", "The high route's two cascades at n3, held back and fitted") + \
        refinement_by_level_section("refinement_by_level_n2_cascade",
                                    "The middle route's network against the high route's cascade at n2") + \
        refinement_by_level_section("refinement_by_level_n1_big",
                                    "The low route's network against its candidate on 20,000-face patches at n1")
    for name, candidate in (("refinement_train_stage_clean", "stage_clean"),
                            ("refinement_train_channel", "the control with the noise channel"),
                            ("refinement_train_bundled_then_cascade", "the bundled model's cascade"),
                            ("refinement_train_n2_scans_control", "the control, at n2 only"),
                            ("refinement_train_n1_low", "the low route's network, at n1 only"),
                            ("refinement_train_n3_cascade", "the bundled model's cascade, at n3 only"),
                            ("refinement_train_n3_control_then_cascade", "the high route's cascade (the control, "
                                                                        "then the second network), at n3 only"),
                            ("refinement_train_n2_control_then_cascade", "the high route's cascade at n2 only"),
                            ("refinement_train_n2_scans_control_wide", "the control at n2, on the wide grid"),
                            ("refinement_train_n1_low_wide", "the low route's network at n1, on the wide grid"),
                            ("refinement_train_n3_cascade_wide", "the bundled model's cascade at n3, on the wide grid"),
                            ("refinement_train_n1_big", "the low route's candidate on 20,000-face patches, at n1 only")):
        out += refinement_section(name, title=f"The refinement chosen the same way for a candidate ({candidate})",
                                  adaptive_is="as chosen for that model")
    return out


def scans_section() -> list[str]:
    result = load("scans")
    if not result:
        return []
    rows = result["rows"]
    body = []
    for mesh in dict.fromkeys(r["mesh"] for r in rows):
        rough = {r["method"]: r["value"] for r in pick(rows, mesh=mesh, metric="roughness")}
        first = pick(rows, mesh=mesh)[0]
        body.append([mesh, f"{first['faces']:,}", f"{rough['input']:.2f}", f"{rough['jaxdenoise']:.2f}",
                     f"{rough['bilateral']:.2f}", f"`{first['picture']}`"])
    return section("Real scans, no ground truth", "scans", result,
                   f"Model: {result['model']}. Roughness: the mean angle (degrees) between the normals of faces "
                   "sharing an edge; read it beside the pictures.") + table(
        ["scan", "faces", "input", "jaxdenoise", "bilateral", "picture"], body)


def clean_input_section(name: str = "clean_input") -> list[str]:
    """The bundled model's row of ``clean_input``; every model's row of a candidates' file."""
    result = load(name)
    if not result:
        return []
    # The bundled default: its routes' files (a dict of hashes), or a single model file's hash.
    bundled = json.dumps(routing.hashes(), sort_keys=True)
    as_key = lambda sha: json.dumps(sha, sort_keys=True) if isinstance(sha, dict) else sha  # noqa: E731
    models = {as_key(r["sha256"]): r["model"] for r in result["rows"]}
    parts = [("clean_input", "clean"), ("n1", "n1")]
    body = []
    for sha, described in models.items():
        rows = [r for r in result["rows"] if as_key(r["sha256"]) == sha]
        if name == "clean_input" and sha != bundled:
            continue
        cells = []
        for key, _ in parts:
            for part in ("", "_near_creases", "_away_from_creases"):
                cells.append(f"{np.mean([r['value'] for r in pick(rows, metric=f'angular_error_raw_normals_{key}{part}')]):.2f}")
        label = "the bundled default (routed)" if sha == bundled else f"{described} ({sha[:12]})"
        body.append([label, ", ".join(dict.fromkeys(r["mesh"] for r in rows))] + cells)
    note = "" if body else " The file holds no rows of the bundled default."
    title = "What the bundled default does to clean meshes" if name == "clean_input" else \
        f"Clean input, candidate models ({name})"
    return section(title, name, result,
                   "Mean angle (degrees) of the raw normals against the clean mesh's own, over the synthetic test "
                   "meshes named, given the clean mesh and one n1 draw; near creases: faces with a neighbour whose "
                   "clean normal is over 20 degrees away." + (" Per mesh, and other models, in the file."
                                                              if name == "clean_input" else " Per mesh in the file.")
                   + note) + table(
        ["model", "meshes", "clean", "clean, near creases", "clean, away", "n1", "n1, near creases", "n1, away"], body)


def unregistered_step_section() -> list[str]:
    result = load("unregistered_step")
    if not result:
        return []
    rows = result["rows"]
    body = [[m, f"{value(rows, method=m, metric='step_s'):.2f}", f"{value(rows, method=m, metric='first_call_s'):.1f}",
             f"{value(rows, method=m, metric='peak_rss_gib'):.2f}",
             f"{1e3 * value(rows, method=m, metric='update_error_clean_normals'):.3f}"]
            for m in dict.fromkeys(r["method"] for r in rows)]
    faces = rows[0]["faces"] if rows else 0
    return section("One gradient of the unregistered loss", "unregistered_step", result,
                   f"On {faces:,} faces; the issue's bar is 8 GB. Last column: how far the vertex update itself "
                   "leaves the mesh from the clean one, given the clean normals (1e-3 diagonal).") + table(
        ["method", "step (s)", "first call (s)", "peak RSS (GiB)", "update error, clean normals"], body)


def figure12_section() -> list[str]:
    files = [(name, load(name)) for name in ("unregistered_figure12", "unregistered_figure12_adaptive")]
    files = [(name, result) for name, result in files if result]
    if not files:
        return []
    out = ["## Learning from unregistered data, paper figure 12 "
           f"({', '.join(f'`{name}.json`' for name, _ in files)})", ""]
    out += [f"- {header(result)}" for _, result in files] + [""]
    out += ["Means over the procedural test cases: vertex distance to the clean surface (1e-3 diagonal) / "
            "angular error (degrees), for each committed model of `experiments/checkpoints/unregistered/`, by the "
            "refinement after its update; last column: the largest relative difference to its training run's "
            "report.", ""]
    refinements = [result.get("refinement", "none") for _, result in files]
    methods = list(dict.fromkeys(r["method"] for _, result in files for r in pick(result["rows"], metric="vertex_distance_mean")))
    body = []
    for method in methods:
        cells = [method]
        for _, result in files:
            rows = result["rows"]
            cells.append(f"{1e3 * value(rows, metric='vertex_distance_mean', method=method):.2f} / "
                         f"{value(rows, metric='angular_error_mean', method=method):.2f}")
        difference = [r["value"] for _, result in files for r in pick(result["rows"], metric="max_relative_difference_to_run",
                                                                    method=method)]
        cells.append(f"{difference[0]:.1e}" if difference else "")
        body.append(cells)
    return out + table(["method"] + [f"refinement {r}" for r in refinements] + ["difference to run"], body)


def multiscale_toy_section(budgets: tuple[int, ...] = (40, 120, 320, 1000)) -> list[str]:
    result = load("multiscale_toy")
    if not result:
        return []
    rows = pick(result["rows"], metric="z_std")
    methods = [m for m in dict.fromkeys(r["method"] for r in rows) if m not in ("start", "multi_scale_figure_7")]
    body = [[m] + [next((f"{r['relative_to_start']:.3f}" for r in rows
                         if r["method"] == m and r["total_iterations"] == b), "") for b in budgets] for m in methods]
    return section("Multi-scale vertex update on the toy bump of figure 7", "multiscale_toy", result,
                   "Spread of z left (over the bump's own) after each total number of iterations, every normal "
                   "+z; lower is flatter. Picture: `multiscale_toy.svg`.") + table(
        ["update"] + [f"{b} iterations" for b in budgets], body)


def cli_section() -> list[str]:
    result = load("cli")
    if not result:
        return []
    rows = result["rows"]
    body = [[r["metric"], f"{r['value']:.3f}", r["unit"], f"{r['faces']:,}" if r.get("faces") else "",
             str(r.get("meshes", ""))] for r in rows]
    return section("Command line, whole process", "cli", result,
                   "Medians of fresh `python -m jaxdenoise` processes after a warm-up run; other work ran "
                   "beside them.") + table(["metric", "median", "unit", "faces per mesh", "meshes"], body)


def clean_section() -> list[str]:
    result = load("clean")
    if not result:
        return []
    rows = [r for r in result["rows"] if r["metric"].startswith(("meshes_", "worst_"))]
    body = [[r["metric"], r.get("method", ""), f"{r['value']:.4g}", r["unit"], r.get("mesh") or ""] for r in rows]
    return section("Clean input comes back unharmed (do no harm)", "clean", result,
                   "Clean test originals and low-poly primitives through `denoise`'s defaults and tuned bilateral "
                   "filtering; targets: at most 0.5% of the diagonal moved and 1 degree. Per mesh in the file.") + \
        table(["summary", "method", "value", "unit", "worst mesh"], body)


def noise_bound_section() -> list[str]:
    result = load("noise_bound")
    if not result:
        return []
    return section("How far the network moves vertices, in units of the estimated noise", "noise_bound", result,
                   f"{len(result['rows'])} rows on training meshes: percentiles of each vertex's move over the noise "
                   "estimate, and the angular error under each bound; the default bound "
                   "(`options.NOISE_BOUND`) was chosen from them.")


def plain_rows_section(name: str, title: str, what: str) -> list[str]:
    result = load(name)
    if not result:
        return []
    body = [[r["metric"], f"{r['value']:.4g}", r["unit"], r.get("mesh") or "", f"{r['faces']:,}" if r.get("faces") else "",
             ", ".join(f"{k}={r[k]}" for k in ("batch", "devices", "note") if k in r)] for r in result["rows"]]
    return section(title, name, result, what) + table(["metric", "value", "unit", "mesh", "faces", "with"], body)


def scale_section() -> list[str]:
    return (plain_rows_section("scale", "A million faces, this library", "One `denoise` with the defaults in a fresh "
                               "process; times ran beside other work.")
            + plain_rows_section("scale_main", "A million faces, the library before the robustness work",
                                 "The same benchmark on the library of commit 4bc2823, for comparison."))


def train_batched_section() -> list[str]:
    return plain_rows_section("train_batched", "Batched and data-parallel training steps",
                              "Examples per second by batch size and device count; two forced host devices on a "
                              "2-core CPU are a correctness check, not a speed claim.")


def start_ab_section() -> list[str]:
    return plain_rows_section("start_ab", "A whole `jaxdenoise denoise` process, the base commit against this checkout",
                              "Alternating runs of the two (A, B, A, B, ...), each with its own warm compilation "
                              "cache, so other load weighs on both alike: compare the two columns of a row, not "
                              "the absolute times (the file records the load average).")


def strong_noise_section(name: str = "strong_noise") -> list[str]:
    result = load(name)
    if not result:
        return []
    rows = result["rows"]
    means = pick(rows, metric="mean_angular_error")
    methods = list(dict.fromkeys(r["method"] for r in means))
    body = [[mesh] + [f"{value(means, mesh=mesh, method=m):.2f}" for m in methods]
            for mesh in dict.fromkeys(r["mesh"] for r in means)]
    for bar in pick(rows, metric="bar_strong_noise_vs_bilateral"):
        body.append([f"**{bar['method']}: mean {bar['value']:.2f} against bilateral's {bar['bar']:.2f}, "
                     f"{'met' if bar['met'] else 'not met'}** (below on {len(bar['meshes_below_bilateral'])} of "
                     f"{len(bar['meshes'])})"] + [""] * len(methods))
    first = f", behind the first stage {result['first_stage']['model']}" if result.get("first_stage") else ""
    return section(f"Noise of {result['strength']} mean edge lengths", name, result,
                   f"Model: {result['model']}{first}. Mean angular error (degrees) over {result['draws']} fresh draws per "
                   "test mesh; bilateral filtering tuned at this strength on the training meshes "
                   f"({result['tuning']['params']}).") + table(["mesh"] + methods, body)


def bar_gap_section() -> list[str]:
    result = load("bar_gap")
    if not result:
        return []
    rows = result["rows"]
    out = []
    for name in result["quality"]:
        gaps = pick(rows, metric="gap_deg", quality=name)
        shares = pick(rows, metric="gap_share_deg", quality=name)
        meshes = list(dict.fromkeys(r["mesh"] for r in shares))
        def cell(mesh, level):
            share = pick(shares, mesh=mesh, level=level)[0]
            return f"{share['value']:+.2f} ({share['ratio_to_baseline']:.2f})"

        body = [[mesh] + [cell(mesh, g["level"]) for g in gaps] for mesh in meshes]
        body.append(["**gap**"] + [f"**{g['value']:+.2f}**" for g in gaps])
        out += section(f"Each test mesh's share of the gap to the bars (`{name}`)", "bar_gap", result,
                       f"Degrees each mesh adds to the level's gap (mean - {result['ratio']} x the best baseline's "
                       "mean; they sum to it), with the mesh's ratio to that baseline in brackets.") + table(
            ["mesh"] + [g["level"] for g in gaps], body)
    return out


def wall_minutes(row: dict) -> str:
    """An arm's wall time in minutes, and how many of its steps it covers where not all."""
    timed, steps = row.get("timed_steps", row.get("steps")), row.get("steps")
    minutes = f"{row['value'] / 60:.0f}"
    return minutes if timed == steps else f"{minutes} ({timed:,} of {steps:,} steps timed)"


def research_section() -> list[str]:
    result = load("research")
    if not result:
        return []
    rows = result["rows"]
    body = []
    for arm in dict.fromkeys(r["arm"] for r in rows):
        mine = pick(rows, arm=arm)
        validation = sorted((r["step"], r["value"]) for r in pick(mine, metric="validation_deg"))
        chamfer = sorted((r["step"], r["value"] * 1e3) for r in pick(mine, metric="validation_chamfer"))
        after = {r["level"]: r["value"] for r in pick(mine, metric="validation_after_update_deg", mesh="mean",
                                                        pipeline="model")}
        crease = pick(mine, metric="crease_error_clean_cad_deg", mesh="mean")
        away = pick(mine, metric="clean_cad_away_from_creases_deg", mesh="mean")
        wall = pick(mine, metric="wall_s")
        by_step = sorted((r["step"], r["value"]) for r in pick(mine, metric="crease_error_by_step_deg"))
        late = pick(mine, metric="crease_error_late_mean_deg")
        checks = validation or chamfer
        body.append([arm, mine[0]["changed"], checks[-1][0] if checks else "",
                     " / ".join(f"{v:.2f}" for _, v in validation)
                     or " / ".join(f"{v:.3f}" for _, v in chamfer) + " (Chamfer, 1e-3 diagonal)",
                     " / ".join(f"{after[level]:.2f}" for level in ("n1", "n2", "n3", "all") if level in after),
                     f"{crease[0]['value']:.2f}" if crease else "", f"{away[0]['value']:.2f}" if away else "",
                     " / ".join(f"{v:.1f}" for _, v in by_step) if by_step else "not scored",
                     f"{late[0]['value']:.2f}" if late else "", wall_minutes(wall[0]) if wall else ""])
    return section("Issue 26's research arms", "research", result,
                   "Short runs from scratch (`python -m experiments.research`); an arm that changes the network "
                   "sees the examples and loss faces of the reference arm, in its order. Validation (degrees) on the held-back training meshes at "
                   "each check (a Chamfer arm's by its loss), the mesh after the vertex update at the end "
                   "(n1 / n2 / n3 / all, degrees; arms run since that was scored), "
                   "then the raw normals' error on the clean CAD training meshes next to a crease "
                   "(over 30 degrees) and away from one, at the last step, at every check (arms run since "
                   "that was scored) and on average over the second half of the run. Per mesh, and the training "
                   "loss per 250 steps, in the file.") + table(
        ["arm", "what changed", "steps", "validation by check", "after the update", "clean CAD, creases",
         "clean CAD, away",
         "creases by check", "creases, second half", "wall (min)"], body)


def _passes_label(row: dict) -> str:
    """A model's label in the by-level tables, with ``xK`` where it ran K times on its own output."""
    passes = row.get("passes", 1)
    return row["model"] if passes == 1 else f"{row['model']} x{passes}"


def validation_levels_section() -> list[str]:
    out = []
    for name, title in (("validation_levels", "Models on the held-back training meshes, by level"),
                        ("validation_levels_cascade", "A cascade on the held-back training meshes, by level"),
                        ("validation_levels_stage_clean3", "Short stages with clean examples, by level"),
                        ("validation_levels_stage_clean_bilateral", "A short stage with bilateral edge inputs"),
                        ("validation_levels_stage_clean_noise", "A short stage with the noise channel"),
                        ("validation_levels_research_noise", "Research arms with and without the noise channel"),
                        ("validation_levels_research_20k", "The long run of the crease winner against the bundled model"),
                        ("validation_levels_research_stages", "Two stages from the long run, by level"),
                        ("validation_levels_research_heads", "Strong noise from step 0 and the identity-started "
                                                             "free head, by level"),
                        ("validation_levels_research_big", "A stage from the long run on 20,000-face patches, "
                                                           "by level"),
                        ("validation_levels_research_sees_bases", "A head shown its bases' distances, by level"),
                        ("validation_levels_lineage", "The bundled model's first stages against the reference arm, "
                                                      "by level"),
                        ("validation_levels_passes", "Models run again on their own output, by level"),
                        ("validation_levels_research_control", "The crease winner's long run and its control "
                                                               "without the channel and the blend-only head"),
                        ("validation_levels_research_channel", "The control with the noise channel, against the "
                                                               "crease winner and the control"),
                        ("validation_levels_after_update", "Raw normals and the mesh after the vertex update, "
                                                           "by level"),
                        ("validation_levels_bundled_then_channel", "Channel networks behind the bundled model, "
                                                                   "by level"),
                        ("validation_levels_chamfer", "A Chamfer stage from the channel network against an "
                                                      "angle stage, by level"),
                        ("validation_levels_stage_chamfer", "A Chamfer stage from the bundled model against "
                                                            "angle stages, by level"),
                        ("validation_levels_bundled_then_cascade", "The bundled model's cascade after the update, "
                                                                   "by level"),
                        ("validation_levels_cascade_high", "The cascade trained on n2 and n3 only, by level"),
                        ("validation_levels_stage_n2", "The control's stage on n2 examples only, by level"),
                        ("validation_levels_control_then_cascade", "The cascade's second network behind the "
                                                                   "control, by level"),
                        ("validation_levels_low_big", "The low route's network against its candidate on "
                                                      "20,000-face patches, by level"),
                        ("validation_levels_uniform_faces", "The channel network's short arm with uniform loss "
                                                            "faces against half next to creases, by level"),
                        ("validation_levels_batch4", "The channel network's short arm with four small patches "
                                                     "per step against one, by level"),
                        ("validation_levels_batch4_20k", "The long run with four small patches per step against "
                                                         "its control and the low route's network, by level"),
                        ("validation_levels_neighbour_weights", "The neighbour-weight arms against themselves with their "
                                                                "learned weights set to a plain mean, by level"),
                        ("validation_levels_reference_neighbours", "The network without the blend, with and "
                                                                   "without neighbour weights, by level"),
                        ("validation_levels_clean_noise_neighbours", "The neighbour-weighted network with the "
                                                                     "channel and clean examples, no blend, by "
                                                                     "level"),
                        ("validation_levels_clean_noise_neighbour_start", "The same network with its neighbour "
                                                                          "weights started at zero, by level")):
        result = load(name)
        if not result:
            continue
        means = [r for r in result["rows"] if r["mesh"] == "mean" and r["metric"] == "validation_raw_deg"]
        updated = [r for r in result["rows"] if r["mesh"] == "mean" and r["metric"] == "validation_after_update_deg"]
        creases = [r for r in result["rows"] if r["mesh"] == "mean" and r["metric"].startswith("clean_cad_")]
        levels = list(dict.fromkeys(r["level"] for r in means))
        parts = [("near", "clean CAD near creases"), ("away", "away")] if creases else []
        after = levels if updated else []
        body = [[model] + [f"{value([r for r in means if _passes_label(r) == model], level=level):.3f}"
                           for level in levels]
                + [f"{value([r for r in updated if _passes_label(r) == model], level=level):.3f}" for level in after]
                + [f"{value(creases, model=model, metric=f'clean_cad_{part}_creases_deg'):.2f}" for part, _ in parts]
                for model in dict.fromkeys(_passes_label(r) for r in means)]
        note = (" Then the raw normals on the clean CAD training meshes themselves, next to creases and away "
                "from them, as the research arms score them (degrees)." if creases else "")
        if any(r.get("passes", 1) > 1 for r in means):
            note += " `B xK`: B run K times, each pass on what the last one and the vertex update left."
        if updated:
            note += (" Columns `after update`: the draw's face normals after the model's vertex update, the mesh "
                     "the pipeline keeps before its refinement (what compares one pass with two).")
        out += section(title, name, result,
                       f"The raw normals' mean angle (degrees) on the draws training validates on "
                       f"({', '.join(result.get('meshes', []))}), per level; `A -> B`: B on what A and the vertex "
                       f"update made of each draw.{note}") + table(
            ["model"] + levels + [f"{level} after update" for level in after] + [h for _, h in parts], body) + [""]
    return out


def blend_bases_section() -> list[str]:
    result = load("blend_bases")
    if not result:
        return []
    rows = result["rows"]
    models = list(dict.fromkeys(r["model"] for r in rows if r["metric"] == "model_all_deg"))
    bases = list(dict.fromkeys(r["basis"] for r in rows if r["metric"] == "basis_all_deg"))
    singles = [b for b in bases if not b.startswith("oracle")]
    body = []
    for mesh_name, level in dict.fromkeys((r["mesh"], r["level"]) for r in rows):
        here = [r for r in rows if r["mesh"] == mesh_name and r["level"] == level]
        best = min(singles, key=lambda b: value(here, metric="basis_all_deg", basis=b))
        cells = [f"{value(here, metric=f'model_{part}_deg', model=m, channel_scale=1.0):.2f}" for m in models
                 for part in ("all", "near")]
        cells += [f"{best} {value(here, metric='basis_all_deg', basis=best):.2f} "
                  f"({value(here, metric='basis_near_deg', basis=best):.2f})"]
        cells += [f"{value(here, metric=f'basis_{part}_deg', basis=b):.2f}" for b in bases if b.startswith("oracle")
                  for part in ("all", "near")]
        body.append([mesh_name, level] + cells)
    head = (["mesh", "level"] + [f"{m}, {part}" for m in models for part in ("all", "near creases")]
            + ["best single basis, all (near)"]
            + [f"{b}, {part}" for b in bases if b.startswith("oracle") for part in ("all", "near creases")])
    out = section("What a blending head could reach, on the held-back CAD meshes", "blend_bases", result,
                  "Mean angle (degrees) of the raw normals against the clean ones, one fresh draw per level on the "
                  "whole mesh, over all faces and over the faces next to a crease; the head's bases alone (the "
                  "best of them here) and the per-face best of them (an oracle no head can beat).") + table(head, body)
    told = [r for r in rows if r["metric"] == "model_all_deg" and r.get("channel_scale", 1.0) != 1.0]
    scales = sorted(set(r["channel_scale"] for r in told) | ({1.0} if told else set()))
    if told:
        cases = list(dict.fromkeys((r["model"], r["mesh"], r["level"]) for r in told))
        out += ["A noise-channel model told the input's estimated noise times a factor (all faces, degrees):", ""]
        body = [[m, mesh_name, level]
                + [f"{value(rows, metric='model_all_deg', model=m, mesh=mesh_name, level=level, channel_scale=x):.2f}"
                   for x in scales] for m, mesh_name, level in cases]
        out += table(["model", "mesh", "level"] + [f"x{x:g}" for x in scales], body)
    return out


def scans_gt_section() -> list[str]:
    result = load("scans_gt")
    if not result:
        return []
    rows = result["rows"]
    means = [r for r in rows if r.get("mesh") == "all"]
    methods = list(dict.fromkeys(r["method"] for r in means))
    body = [[m, f"{value(means, method=m, metric='mean_angular_error'):.2f}",
             f"{value(means, method=m, metric='mean_vertex_distance'):.2e}"] for m in methods]
    n = means[0]["scans"] if means else 0
    rule = result.get("terrace_rule", {})
    return section("Simulated depth-camera scans with ground truth", "scans_gt", result,
                   f"Means over {n} scans of the test meshes (320 x 240, Kinect v1 noise along the rays); baselines "
                   "tuned on scans of training meshes; each model with free and depth-only vertex motion. Bars: "
                   f"{result.get('bars')}. The noise bound's terrace rule: {rule}.") + table(
        ["method", "angular error (deg)", "vertex distance (diagonal)"], body)


def noise_channel_section() -> list[str]:
    result = load("noise_channel")
    if not result:
        return []
    means = [r for r in result["rows"] if r["mesh"] == "mean"]
    inputs = list(dict.fromkeys(r["input"] for r in means))
    cell = lambda metric, name: next((f"{r['value']:.2f} ({r['min']:.2f}-{r['max']:.2f})" for r in means  # noqa: E731
                                      if r["metric"] == metric and r["input"] == name), "")
    body = [[name, cell("noise_channel_whole_mesh", name), cell("noise_channel_patch", name)] for name in inputs]
    gap = value(result["rows"], metric="noise_channel_patch_minus_whole_abs_max")
    return section("The noise channel on the training meshes", "noise_channel", result,
                   f"`noise_level.noise_channel` (units of n2's noise) of each training mesh and of one "
                   f"{result.get('patch_faces')}-face patch of it: mean (min-max) over the meshes per input; the "
                   f"largest difference between a patch and its mesh: {gap:.2f}.") + table(
        ["input", "whole mesh", "patch"], body)


def routing_quality_section() -> list[str]:
    out = []
    for name in ("routing_quality_winner_x2_bundled", "routing_quality_channel_x2_bundled",
                 "routing_quality_winner_bundled_cascade", "routing_quality_winner_bundled_cascade_without_refinement",
                 "routing_quality_three", "routing_quality_three_without_refinement",
                 "routing_quality_three_control", "routing_quality_three_control_without_refinement",
                 "routing_quality_three_stage_clean", "routing_quality_low_big",
                 "routing_quality_low_big_without_refinement"):
        result = load(name)
        if not result:
            continue
        files = result["quality"]
        for t in dict.fromkeys(r["threshold"] for r in result["rows"]):
            here = [r for r in result["rows"] if r["threshold"] == t]
            cases = [r for r in here if r["metric"] == "angular_error"]
            total = sum(r["draws"] for r in cases)
            if len(files) == 2:
                sent = sum(r["routed_low"] for r in cases)
                how = (f"Each test case scored by `{files[0]}` where the noise channel reads below {t:g} ({sent} of "
                       f"{total} cases), by `{files[1]}` elsewhere")
                title = f"Two models routed by the noise reading on the test set, threshold {t:g}"
            else:
                cuts = result["cuts"]
                sent = [sum(r["routed_to"][k] for r in cases) for k in range(len(files))]
                spans = [f"below {cuts[0]:g}"] + [f"from {a:g} to {b:g}" for a, b in zip(cuts, cuts[1:])] \
                    + [f"from {cuts[-1]:g}"]
                how = "Each test case scored by " + ", ".join(
                    f"`{f}` where the noise channel reads {span} ({n} of {total} cases)"
                    for f, span, n in zip(files, spans, sent))
                title = f"{len(files)} models routed by the noise reading on the test set, cuts {t}"
            out += section(title, name, result, how + "; the bars computed again on the routed cases.") \
                + bars_table(here) + [""]
    return out


def routing_section(name: str = "routing") -> list[str]:
    result = load(name)
    if not result:
        return []
    rows = result["rows"]
    metric = result.get("metric", "validation_raw_deg")  # files from before --after-update hold raw normals
    levels = list(dict.fromkeys(r["level"] for r in rows if r["metric"] == metric))
    body = [[f"{t:g}"] + [f"{value(rows, metric=metric, threshold=t, level=level):.3f} "
                          f"({value(rows, metric='routed_low', threshold=t, level=level):.0f} low)" for level in levels]
            + [f"{value(rows, metric=f'clean_cad_{part}_creases_deg', threshold=t):.2f}" for part in ("near", "away")]
            for t in dict.fromkeys(r["threshold"] for r in rows)]
    low, high = (f"{m} x{k}" for m, k in (result["low"], result["high"]))
    scored = ("the mean angle of the face normals after each model's vertex update" if metric != "validation_raw_deg"
              else "the raw normals' mean angle")
    title = "Two models routed by the noise reading" + (", after the update" if name != "routing" else "")
    title += ", the high one a cascade" if " -> " in result["high"][0] else ""
    levels_files = result["levels"] if isinstance(result["levels"], str) else " + ".join(result["levels"])
    return section(title, name, result,
                   f"Each held-back draw of `{levels_files}` goes to {low} where the noise channel reads below "
                   f"the threshold and to {high} elsewhere (how many went low in brackets); {scored} "
                   "per level (degrees), then the routed model's on the clean CAD training meshes, "
                   "next to creases and away.") + table(
        ["threshold"] + levels + ["clean CAD near creases", "away"], body)


SECTIONS = (core_section, network_section, vertex_update_section, coarsening_section, train_section,
            baselines_section, quality_section, options_section, refinement_section, candidate_refinement_section,
            scans_section,
            clean_input_section, lambda: clean_input_section("clean_input_stage_clean"),
            lambda: clean_input_section("clean_input_research_20k"),
            lambda: clean_input_section("clean_input_low_big"),
            unregistered_step_section, figure12_section, multiscale_toy_section, cli_section, clean_section,
            noise_bound_section, scale_section, train_batched_section, start_ab_section, strong_noise_section,
            lambda: strong_noise_section("strong_noise_bundled_then_cascade"), research_section,
            validation_levels_section, routing_section, lambda: routing_section("routing_after_update"),
            lambda: routing_section("routing_after_update_winner_cascade"),
            routing_quality_section, blend_bases_section, noise_channel_section, scans_gt_section, bar_gap_section)


def render() -> str:
    out = ["# Benchmark results", "",
           "Generated by `python -m benchmarks.summary` from the files in `benchmarks/results/` (do not edit by "
           "hand); each section names the command that wrote its file, and the machine and date the file records.",
           ""]
    for make in SECTIONS:
        out += make()
    return "\n".join(out).rstrip("\n") + "\n"


def main() -> int:
    OUT.write_text(render())
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
