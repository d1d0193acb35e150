"""Two models routed by the input's noise reading: on the held-back training meshes, or on the
test set.

    python -m benchmarks.bench_routing --levels NAME [NAME ...] --low MODEL[xK] --high MODEL[xK] [--after-update]
        [--thresholds T,T,...] [--name NAME]
    python -m benchmarks.bench_routing --quality LOW_NAME HIGH_NAME [--thresholds T,T,...] [--name NAME]
    python -m benchmarks.bench_routing --quality NAME NAME NAME ... --cuts T,T,... [--name NAME]

A research measurement, not in the product. The noise channel's reading
(:func:`jaxdenoise.noise_level.noise_channel`: near 0 on a clean mesh, higher the stronger the
noise; ``bench_noise_channel`` measures it per level) picks one model per mesh: ``--low`` where the
reading is below the threshold, ``--high`` elsewhere. Each routed draw is then exactly one model's
output on it, so its error is that model's row in a ``bench_validation_levels`` file (``--levels
NAME``, which must hold both models at those passes and a network with the noise channel, whose
first-pass rows carry each draw's reading); nothing is run again for the draws. Several files are
read as one (:func:`merged_rows`: they must agree on every row they share, which is how one
knows they hold the same draws). ``MODEL`` is a model's label in those files (its path from the
checkout; ``FIRST -> SECOND`` for a cascade scored with ``--first-stage FIRST``), ``xK`` its
passes (default 1). The clean CAD training meshes are
routed by their own reading, and the routed model's crease error on them is measured here
(:func:`experiments.evaluation.crease_errors`; two passes through a first stage of the model
itself).

Rows, per threshold: the routed mean per level (``validation_raw_deg``; with ``--after-update``
``validation_after_update_deg``, the mesh after each model's vertex update, which is what the
pipeline keeps and what compares models with one pass against models with two), how many draws
went to ``--low`` (``routed_low``), and the clean CAD crease error near and away from creases.

With ``--quality``, the same routing of the test cases of two ``bench_quality`` results files
(``LOW_NAME`` below the threshold, ``HIGH_NAME`` elsewhere), which must hold the same cases (the
same noisy inputs), one of them each case's ``noise_reading``; each routed case keeps every row of
the file it was routed to, and the issue's bars are computed again on them
(:func:`benchmarks.quality_bars.bars`). Rows, per threshold: each test mesh's and level's mean
``angular_error`` with ``routed_low`` draws, then the ``bar_*`` rows. With three or more files and
``--cuts``, one routing: a case goes to the first file below the first cut, to the next between
it and the second, and so on (a middle model for the middle readings).

Writes ``benchmarks/results/routing.json`` (``NAME.json`` with ``--name``).
"""

from __future__ import annotations

import argparse
import json
import math
import re
from collections import defaultdict

import numpy as np

from benchmarks.common import REPO, RESULTS, meshes_or_say_why, result_name, write_results
from benchmarks.quality_bars import bars, model_and_about
from experiments import evaluation
from experiments.configs import get_config
from jaxdenoise import noise_level, pipeline, training

METRIC = "validation_raw_deg"
DEFAULT_THRESHOLDS = (0.6, 0.8, 1.0, 1.2)
AFTER_UPDATE = "validation_after_update_deg"


def model_and_passes(text: str) -> tuple[str, int]:
    """``("label", K)`` from ``label`` or ``labelxK`` (K 1 or 2: two passes are what the crease
    measurement can chain)."""
    found = re.fullmatch(r"(.+?)x(\d+)", text)
    label, passes = (found[1], int(found[2])) if found else (text, 1)
    if passes not in (1, 2):
        raise argparse.ArgumentTypeError(f"{text!r}: one or two passes, not {passes}")
    return label, passes


def thresholds(text: str) -> list[float]:
    """Comma-separated non-negative readings."""
    try:
        values = [float(t) for t in text.split(",") if t.strip()]
    except ValueError:
        values = []
    if not values or any(not (v >= 0 and math.isfinite(v)) for v in values):
        raise argparse.ArgumentTypeError(f"expected comma-separated readings >= 0, got {text!r}")
    return values


def merged_rows(files: dict[str, list[dict]]) -> list[dict]:
    """The rows of several ``bench_validation_levels`` files (``{name: rows}``) as one list, each row
    once. Files scored on different draws cannot be routed together: a row that two files share
    (the same metric, model, passes, mesh and level) must have the same value in both (to 1e-6),
    else ValueError names it and both files."""
    seen, out = {}, []
    for name, rows in files.items():
        for r in rows:
            key = (r["metric"], r["model"], r.get("passes", 1), r["mesh"], r["level"])
            if key in seen:
                other, value = seen[key]
                if abs(value - r["value"]) > 1e-6:
                    raise ValueError(f"{key} is {value} in {other} and {r['value']} in {name}: not the same draws")
                continue
            seen[key] = (name, r["value"])
            out.append(r)
    return out


def stages_of(label: str) -> tuple[str, str | None]:
    """``(model, first stage or None)`` of a levels file's label: ``"A -> B"`` is B behind A."""
    first, arrow, second = label.partition(" -> ")
    return (second, first) if arrow else (label, None)


def draws_of(rows: list[dict], low: tuple[str, int], high: tuple[str, int],
             metric: str = METRIC) -> dict[tuple, tuple]:
    """``{(mesh, level): (low value, high value, reading)}`` over the draws of a levels file's
    ``rows`` (their ``metric``); a draw missing either model or a reading raises ValueError naming it."""
    values = {(r["model"], r["passes"], r["mesh"], r["level"]): r["value"]
              for r in rows if r["metric"] == metric and r["mesh"] != "mean"}
    if not values:  # a file from before the after-update rows, say
        raise ValueError(f"the file holds no {metric} rows of any draw")
    # What the channel read on the draw itself: a later pass or stage reads what the first made of it.
    readings = {(r["mesh"], r["level"]): r["noise_reading"]
                for r in rows if r["metric"] == METRIC and "noise_reading" in r and r["mesh"] != "mean"
                and r.get("passes", 1) == 1 and " -> " not in r["model"]}
    keys = sorted({(mesh, level) for (_, _, mesh, level) in values})
    out = {}
    for mesh, level in keys:
        pair = [values.get((*side, mesh, level)) for side in (low, high)]
        for side, value in zip((low, high), pair):
            if value is None:
                raise ValueError(f"no row of {side[0]} at {side[1]} pass(es) for {mesh} {level} ({metric}); the file holds "
                                 f"{sorted({(m, p) for (m, p, _, _) in values})}")
        if (mesh, level) not in readings:
            raise ValueError(f"no noise reading for {mesh} {level}: the file holds no network with the noise channel")
        out[mesh, level] = (pair[0], pair[1], readings[mesh, level])
    return out


def route(draws: dict[tuple, tuple], threshold: float) -> dict[str, tuple[float, int, int]]:
    """``{level: (mean error, draws sent to low, draws)}`` with each draw taking the low model's
    value where its reading is below ``threshold`` and the high model's elsewhere."""
    per_level = defaultdict(list)
    for (_, level), (low, high, reading) in draws.items():
        per_level[level].append((low, True) if reading < threshold else (high, False))
    return {level: (float(np.mean([v for v, _ in picked])), sum(s for _, s in picked), len(picked))
            for level, picked in per_level.items()}


def cases_of(rows: list[dict]) -> dict[tuple, list[dict]]:
    """``{(source, mesh, level, draw): [rows]}`` of a bench_quality file's per-case rows."""
    cases = defaultdict(list)
    for r in rows:
        if not r["metric"].startswith("bar_"):
            cases[r["source"], r["mesh"], r["level"], r["draw"]].append(r)
    return cases


def route_cases(low_rows: list[dict], high_rows: list[dict], threshold: float) -> list[dict]:
    """Every case's rows from the low file where its noise reading is below ``threshold``, from the
    high file elsewhere, each tagged ``routed`` ("low" or "high"): :func:`route_cases_between` with
    two files."""
    routed = route_cases_between([low_rows, high_rows], [threshold])
    return [{**r, "routed": ("low", "high")[r["routed"]]} for r in routed]


def route_cases_between(files: list[list[dict]], cuts: list[float]) -> list[dict]:
    """Every case's rows from ``files[k]`` where its noise reading lies in ``[cuts[k - 1], cuts[k])``
    (below the first cut: the first file; at or above the last: the last), each tagged ``routed``
    with ``k``. ``cuts``: one fewer than the files, ascending. The reading comes from whichever file
    has it (an older file has none); the same draw is told by the noisy input's error, which must
    agree. Files whose cases or noisy inputs differ, or that all lack a reading, raise ValueError
    naming the first difference."""
    if len(cuts) != len(files) - 1 or list(cuts) != sorted(cuts):
        raise ValueError(f"{len(files)} files need {len(files) - 1} ascending readings between them, not {cuts}")
    cases = [cases_of(rows) for rows in files]
    for other in cases[1:]:
        if other.keys() != cases[0].keys():
            raise ValueError(f"the files hold different cases: {sorted(cases[0].keys() ^ other.keys(), key=str)[:3]} ...")

    def first(rows, metric):
        return next((r["value"] for r in rows if r["metric"] == metric), None)

    out = []
    for key in cases[0]:
        noisy = [first(c[key], "angular_error_noisy") for c in cases]
        if any(v is None for v in noisy) or max(noisy) - min(noisy) > 1e-9:
            raise ValueError(f"{key}: the noisy input's error is {' / '.join(map(str, noisy))} in the files: "
                             "not the same draw")
        reading = next((v for v in (first(c[key], "noise_reading") for c in cases) if v is not None), None)
        if reading is None:
            raise ValueError(f"no noise_reading row for {key} in any file: score one model with the current "
                             "bench_quality")
        k = int(np.searchsorted(cuts, reading, side="right"))
        out += [{**r, "routed": k} for r in cases[k][key]]
    return out


def quality_rows_between(files: list[list[dict]], cuts: list[float]) -> list[dict]:
    """The test cases of ``files`` routed between ``cuts`` (:func:`route_cases_between`): per test
    mesh and level the routed mean ``angular_error``, the draws sent to the first file
    (``routed_low``) and to each (``routed_to``); then the bars on the routed cases. Rows carry ``threshold``: the cut with two files, the
    cuts joined by "/" with more."""
    routed = route_cases_between(files, cuts)
    tag = cuts[0] if len(cuts) == 1 else "/".join(f"{c:g}" for c in cuts)
    groups = defaultdict(list)
    for r in routed:
        if r["metric"] == "angular_error":
            groups[r["source"], r["mesh"], r["level"]].append(r)
    rows = [{"metric": "angular_error", "unit": "deg", "threshold": tag, "source": source, "mesh": mesh_name,
             "level": level, "faces": found[0]["faces"], "draws": len(found),
             "routed_low": sum(r["routed"] == 0 for r in found),
             "routed_to": [sum(r["routed"] == k for r in found) for k in range(len(files))],
             "value": float(np.mean([r["value"] for r in found]))}
            for (source, mesh_name, level), found in groups.items()]
    names = sorted({r["mesh"] for r in routed if r["source"] == "fresh"})
    return rows + [{**bar, "threshold": tag} for bar in bars(routed, names)]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    chosen = parser.add_mutually_exclusive_group(required=True)
    chosen.add_argument("--levels", type=result_name, nargs="+",
                        help="bench_validation_levels results names, read as one (they must hold the same draws)")
    chosen.add_argument("--quality", type=result_name, nargs="+", metavar="NAME",
                        help="bench_quality results names: below the threshold, and at or above it; with more "
                             "than two, in the order of --cuts")
    parser.add_argument("--low", type=model_and_passes, help="with --levels: the model below the threshold")
    parser.add_argument("--high", type=model_and_passes, help="with --levels: the model at or above it")
    parser.add_argument("--after-update", action="store_true",
                        help="with --levels: route the errors of the mesh after the vertex update, not the raw normals")
    parser.add_argument("--thresholds", type=thresholds, help="readings to route at, one routing each "
                        f"(default {','.join(f'{t:g}' for t in DEFAULT_THRESHOLDS)})")
    parser.add_argument("--cuts", type=thresholds,
                        help="with --quality and more than two files: the readings between them, ascending")
    parser.add_argument("--name", type=result_name, default="routing")
    args = parser.parse_args(argv)
    if args.quality and (args.low or args.high):
        parser.error("--low and --high name models of a --levels file; --quality names its two files")
    if args.quality and args.after_update:
        parser.error("--after-update routes a --levels file; a --quality file's errors are the mesh's already")
    if args.quality and len(args.quality) < 2:
        parser.error("--quality routes two or more files")
    if args.quality and len(args.quality) > 2 and args.thresholds is not None:
        parser.error("three or more --quality files are routed once, between --cuts; --thresholds is for two")
    args.thresholds = list(DEFAULT_THRESHOLDS) if args.thresholds is None else args.thresholds
    if args.quality and len(args.quality) != 2 and (args.cuts is None or len(args.cuts) != len(args.quality) - 1
                                                    or args.cuts != sorted(args.cuts)):
        parser.error(f"{len(args.quality)} --quality files need --cuts with {len(args.quality) - 1} ascending readings")
    if args.cuts is not None and not (args.quality and len(args.quality) > 2):
        parser.error("--cuts routes three or more --quality files; two take --thresholds")
    if args.levels and (args.low is None or args.high is None):
        parser.error("--levels needs --low and --high")
    missing = [n for n in (args.quality or args.levels) if not (RESULTS / f"{n}.json").is_file()]
    if missing:
        parser.error(f"no results file {', '.join(str(RESULTS / f'{n}.json') for n in missing)}")
    try:
        return quality_main(args) if args.quality else levels_main(args)
    except ValueError as error:  # files that cannot be routed: say which and why
        parser.error(str(error))


def quality_main(args) -> int:
    """``--quality``: the test cases of two bench_quality files, routed."""
    files = [json.loads((RESULTS / f"{n}.json").read_text())["rows"] for n in args.quality]
    rows = []
    for cuts in ([[t] for t in args.thresholds] if len(files) == 2 else [args.cuts]):
        found = quality_rows_between(files, cuts)
        t = found[0]["threshold"]
        rows += found
        print(f"threshold {t}:", " ".join(f"{b['level']} {b['value']:.2f} ({'met' if b['met'] else 'not met'})"
                                          for b in found if b["metric"] == "bar_fresh_vs_best_baseline"), flush=True)
    path = write_results(args.name, rows, {"quality": args.quality, **({"cuts": args.cuts} if args.cuts else {})})
    print(f"wrote {path}")
    return 0


def levels_main(args) -> int:
    """``--levels``: the held-back draws of a bench_validation_levels file, routed, and the clean
    CAD training meshes by their own readings."""
    metric = AFTER_UPDATE if args.after_update else METRIC
    rows = merged_rows({n: json.loads((RESULTS / f"{n}.json").read_text())["rows"] for n in args.levels})
    draws = draws_of(rows, args.low, args.high, metric)
    root = meshes_or_say_why()
    if root is None:
        return 0
    pipeline.enable_compilation_cache()
    config = get_config("bundled").replace(data=str(root / "synthetic"))
    cad = [m for m in training.load_cnr_meshes(config.data) if m.category == "cad"]
    readings = {m.name: noise_level.noise_channel(m.vertices, m.faces) for m in cad}
    creases = {}
    load = lambda label: model_and_about(None if label == "bundled" else REPO / label)[:2]  # noqa: E731
    for side in (args.low, args.high):
        label, first = stages_of(side[0])
        if first is not None and side[1] == 2:
            raise ValueError(f"{side[0]}: a cascade's crease error is measured for one pass, not two")
        params, network = load(label)
        front = load(first) if first is not None else (params, network) if side[1] == 2 else None
        creases[side] = evaluation.crease_errors(params, network, cad, evaluation.CREASE_DEGREES, first_stage=front)
    rows = []
    for t in args.thresholds:
        for level, (mean, to_low, n) in sorted(route(draws, t).items()):
            rows += [{"metric": metric, "unit": "deg", "threshold": t, "mesh": "mean", "level": level, "meshes": n,
                      "value": mean},
                     {"metric": "routed_low", "unit": "draws", "threshold": t, "mesh": "all", "level": level,
                      "meshes": n, "value": to_low}]
        routed = {m.name: creases[args.low if readings[m.name] < t else args.high][m.name] for m in cad}
        for part in ("near", "away"):
            values = evaluation.crease_part_values(routed, part)
            rows.append({"metric": f"clean_cad_{part}_creases_deg", "unit": "deg", "threshold": t, "mesh": "mean",
                         "meshes": len(values), "value": float(np.mean(values))})
        print(f"threshold {t}:", " ".join(f"{r['level']} {r['value']:.3f}" for r in rows
                                          if r.get("threshold") == t and r["metric"] == metric),
              " ".join(f"{r['metric'].split('_')[2]} creases {r['value']:.2f}" for r in rows
                       if r.get("threshold") == t and r["metric"].startswith("clean_cad")), flush=True)
    path = write_results(args.name, rows, {"levels": args.levels, "metric": metric, "low": list(args.low), "high": list(args.high),
                                           "clean_cad_readings": readings})
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
