"""Makes a training checkpoint the shipped model: ``jaxdenoise/weights/model.msgpack`` and its card.

    python -m experiments.ship runs/bundled/checkpoint.msgpack    # the weights, then the card
    python -m benchmarks.bench_quality                             # scores the bundled weights
    python -m experiments.ship --card                              # the card again, with the scores

The card (``jaxdenoise/weights/MODEL_CARD.md``) says what the weights were trained on, how long,
with which configuration, and the test-set numbers of ``benchmarks/results/quality.json`` when
that file scored these very weights (it records their SHA-256).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

import jax
import numpy as np

from experiments.evaluation import bars_table, stage_history
from jaxdenoise import refinement, routing, training, weights
from jaxdenoise.unet import UNetConfig

PACKAGE_WEIGHTS = Path(__file__).resolve().parent.parent / "jaxdenoise" / "weights"
QUALITY = Path(__file__).resolve().parent.parent / "benchmarks" / "results" / "quality.json"
CHECKPOINTS = Path(__file__).resolve().parent / "checkpoints"
# The stages behind the bundled weights.
STAGES = CHECKPOINTS / "bundled" / "stages.json"


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def model_bytes(checkpoint: Path, params, network) -> bytes:
    """The model file to ship for ``checkpoint``: the one its run wrote beside it, or the one
    already bundled, byte for byte, where that holds these very parameters and network; else a
    fresh serialisation.

    Why: ``bench_quality`` scores a model file and records its SHA-256, and the card shows those
    scores only for weights of that SHA. A fresh serialisation holds the same numbers but may
    differ in bytes (the fields of an older configuration are written anew)."""
    fresh = weights.model_to_bytes(params, network)
    for beside in (checkpoint.parent / weights.BUNDLED, PACKAGE_WEIGHTS / weights.BUNDLED):
        same = _same_model(beside, params, network)
        if same:
            return beside.read_bytes()
    return fresh


def _same_model(path: Path, params, network) -> bool:
    """Whether the model file at ``path`` holds exactly ``params`` and ``network``."""
    try:
        their_params, their_network = weights.load_model(path)
    except weights.WeightsError:  # missing or not a model file
        return False
    same = (their_network == network
            and jax.tree_util.tree_structure(their_params) == jax.tree_util.tree_structure(params)
            and all(np.array_equal(np.asarray(a), np.asarray(b))
                    for a, b in zip(jax.tree_util.tree_leaves(their_params), jax.tree_util.tree_leaves(params))))
    return same


def ship(checkpoint: Path, stages: Path = STAGES) -> Path:
    """Writes the checkpoint's parameters and network configuration as the bundled model, and
    ``provenance.json`` beside it (the training configuration, history summary and the file that
    lists the training stages, ``stages``)."""
    run = training.read_saved_run(checkpoint)
    path = PACKAGE_WEIGHTS / weights.BUNDLED
    path.write_bytes(model_bytes(checkpoint, run.params, run.network))
    validation = [(h["step"], h["validation"]) for h in run.history if "validation" in h]
    provenance = {
        "checkpoint": str(checkpoint),
        "steps": run.step,
        "training": run.config,
        "validation_by_step": validation,
        "sha256": sha256(path),
        "stages": str(stages.resolve().relative_to(CHECKPOINTS.parent.parent)),
    }
    (PACKAGE_WEIGHTS / "provenance.json").write_text(json.dumps(provenance, indent=1) + "\n")
    return path


# The networks of the default's other routes (jaxdenoise.routing): each file is its source's model
# file byte for byte (a test checks it), and what trained it.
ROUTE_SOURCES = {
    "low_noise.msgpack": (
        "experiments/checkpoints/research/blend_only_clean_noise_20k/model.msgpack",
        "the research arm `blend_only_clean_noise_20k` (`experiments/research.py`): from scratch, 20,000 steps on "
        "5,000-face patches with 2,000 loss faces, the rate cosine-decayed from 1e-3 to 1e-5, a sixth of the "
        "examples clean; its level-0 head outputs only a learned per-face blend of the face's noisy normal, its "
        "neighbourhood means and bilateral passes, and it reads the input's noise level "
        "(`UNetConfig.noise_channel`), so on a clean mesh it returns the input's normals"),
    "middle_noise.msgpack": (
        "experiments/checkpoints/scans_control/model.msgpack",
        "a short stage from `model.msgpack`: 600 steps at 5e-5 (cosine) on 8,000-face patches with the border "
        "channel (`python -m experiments.synthetic --config scans --set scan_views=0`)"),
    "high_noise_second.msgpack": (
        "experiments/checkpoints/cascade/model.msgpack",
        "`model.msgpack` fine-tuned the same short way on what `model.msgpack` and the vertex update make of "
        "each example (`python -m experiments.synthetic --config cascade`, `jaxdenoise.training.cascade`)"),
}
ROUTE_WORDS = {"low": "below {hi}", "middle": "from {lo} to {hi}", "high": "from {lo}"}

CLEAN_INPUT = QUALITY.parent / "clean_input.json"
CAD_MESHES = ("joint", "part_Lp", "sharp_sphere")


def _crease_sentence() -> str:
    """What ``clean_input.json`` measured for the default shipped now (its routes' files and
    refinements) on clean CAD meshes, or nothing."""
    if not CLEAN_INPUT.is_file():
        return ""
    found = json.loads(CLEAN_INPUT.read_text())
    # The file names each model it scored once (the default with its routes); its rows, by hash.
    if not any(routing.is_current(about) for about in found.get("models", [])):
        return ""
    rows = [r for r in found["rows"] if r.get("sha256") == routing.hashes() and r["mesh"] in CAD_MESHES]
    near = [r["value"] for r in rows if r["metric"] == "angular_error_raw_normals_clean_input_near_creases"]
    away = [r["value"] for r in rows if r["metric"] == "angular_error_raw_normals_clean_input_away_from_creases"]
    if len(near) != len(CAD_MESHES) or len(away) != len(CAD_MESHES):
        return ""
    def spread(values):  # "0.0", not "0.0-0.0", where every mesh rounds alike
        low, high = f"{min(values):.1f}", f"{max(values):.1f}"
        return low if low == high else f"{low}-{high}"

    return (f" Given a clean CAD test mesh ({', '.join(CAD_MESHES)}), its normals are {spread(near)} "
            f"degrees off on the faces next to a crease and {spread(away)} degrees off elsewhere "
            "(`benchmarks/results/clean_input.json`).")


# Training steps in the authors' code (``../shared/docs/reference.md``): the default and an older setting.
REFERENCE_STEPS = 20_000
REFERENCE_STEPS_OLDER = 300_000


def _final_validation(stage: dict) -> float | None:
    if not (CHECKPOINTS.parent.parent / stage["history"]).is_file():
        return None
    values = [h["validation"] for h in stage_history(stage) if "validation" in h]
    return values[-1] if values else None


def _length_sentence(stages: list) -> str:
    """How long the run was, stage by stage, and the validation at the end of each stage."""
    total = sum(s["steps"] for s in stages)
    ends = [_final_validation(s) for s in stages]
    if total < REFERENCE_STEPS:
        out = f"It is a short run: {total:,} steps from scratch (the reference's default is {REFERENCE_STEPS:,})"
    else:
        # Past the default, the run is still far from the older setting, and all but its first
        # stage ran at restarted, decaying rates below the reference's constant 1e-3.
        out = (f"It has {total:,} steps from scratch: past the reference's default of {REFERENCE_STEPS:,}, far short of "
               f"its older setting of {REFERENCE_STEPS_OLDER:,}")
    out += ", in stages of " + ", ".join(f"{s['steps']:,}" for s in stages) + ", listed above. "
    out += ("Initialised to each layer's width, it gained in every stage")
    if all(v is not None for v in ends):
        out += ": validation " + ", ".join(f"{v:.2f}" for v in ends) + " degrees at their ends"
    return out + " (`experiments/FINDINGS.md` tells what each stage changed and what was tried besides)."


def _baseline_ratios(scored: dict | None) -> str:
    """``" (its mean is 1.09 / 0.99 / 0.97 times that baseline's at n1 / n2 / n3)"`` from the bar
    rows of ``quality.json`` (None where it did not score these weights: nothing)."""
    if scored is None:
        return ""
    ratios = {r["level"]: r["ratio"] for r in scored["rows"] if r["metric"] == "bar_fresh_vs_best_baseline"}
    if not ratios:
        return ""
    levels = sorted(ratios)
    return (f" (its mean is {' / '.join(f'{ratios[k]:.2f}' for k in levels)} times that baseline's at "
            f"{' / '.join(levels)})")


def _route_lines() -> list[str]:
    """The routes' table: the readings each takes, its networks in turn, its refinement."""
    lines = ["| route | noise reading | networks, in turn (each then the vertex update) | then |", "|---|---|---|---|"]
    low = 0.0
    for route in routing.ROUTES:
        when = ROUTE_WORDS[route.name].format(lo=f"{low:g}", hi=f"{route.below:g}")
        then = ("`denoise`'s adaptive refinement" if route.adaptive is refinement.ADAPTIVE else
                f"the adaptive refinement chosen for its output (flat-share threshold {route.adaptive['threshold']:.3f})")
        lines.append(f"| {route.name} | {when} | " + ", then ".join(f"`{f}`" for f in route.files) + f" | {then} |")
        low = route.below
    return lines


def _network_lines(hashes: dict) -> list[str]:
    lines = []
    for name in hashes:
        if name == weights.BUNDLED:
            what = "the bundled network (`jaxdenoise.weights.bundled_model()`); its training is below"
        else:
            source, what = ROUTE_SOURCES[name]
            what = f"{what}; from `{source}`"
        lines.append(f"- `{name}`: {what}. SHA-256 `{hashes[name]}`.")
    if weights.BUNDLED not in hashes:  # the parent of the others, and what a caller's load() gives
        lines.append(f"- `{weights.BUNDLED}`: the bundled network (`jaxdenoise.weights.load()`), in no route itself: "
                     "the parent of `middle_noise.msgpack` and the network whose output `high_noise_second.msgpack` "
                     f"was trained on; its training is below. SHA-256 `{sha256(PACKAGE_WEIGHTS / weights.BUNDLED)}`.")
    return lines


def card() -> str:
    provenance = json.loads((PACKAGE_WEIGHTS / "provenance.json").read_text())
    hashes = routing.hashes()
    training = provenance["training"]
    model_sha = sha256(PACKAGE_WEIGHTS / weights.BUNDLED)
    stages_file = CHECKPOINTS.parent.parent / provenance["stages"]
    listed = json.loads(stages_file.read_text())
    stages = listed["stages"]
    lines = [
        "# The bundled default", "",
        "`denoise(mesh)` with no network of the caller's reads the input's noise first "
        "(`jaxdenoise.noise_level.noise_channel`: near 0 on a clean mesh, about 1 at the paper's n2) and takes one "
        "route (`jaxdenoise.routing`). The cuts come from the training meshes' readings, which separate the levels "
        "(n2 0.82-1.03, n3 1.18-1.41). Each file is a flax msgpack model file (no pickle) in `jaxdenoise/weights/`.",
        "", *_route_lines(), "", "## The networks", "", *_network_lines(hashes), "",
        "## `model.msgpack`'s training", "",
        "- Data: the 24 originals of `synthetic/train` of the CNR-layout meshes (`../shared/meshes`) with fresh "
        "noise along the normals at n1-n3, levels mixed; where one of the three real noisy training files exists "
        "for the drawn mesh and level (bunny n2, fandisk n3, julius n2), it is used half the time. Held back for "
        "validation by a seeded draw: cad, casting, sheep. No test mesh was ever trained on.",
        # Each stage names its own learning rate below; the last one's alone would mislead.
        f"- Run: Adam{'' if len(stages) > 1 else ' ' + str(training['learning_rate'])}, "
        f"{training['patch_faces']}-face breadth-first patches, "
        f"{training['sampled_faces']} sampled faces per step, a fresh random rotation per step, the L1 angle loss; "
        f"in {len(stages)} stage{'s' if len(stages) > 1 else ''} on the 2-core CPU "
        f"({sum(s['steps'] for s in stages):,} steps in all; "
        f"`{stages_file.relative_to(CHECKPOINTS.parent.parent)}`: {listed['about']}):",
    ]
    lines += [f"  {i}. {s['steps']:,} steps, stage `{s['config']}` of `experiments/configs/bundled.py`: {s['what']}."
              for i, s in enumerate(stages)]
    lines += [
        f"- Network: {json.dumps(UNetConfig.from_dict(training['network']).to_dict())}. `frame: principal_axes` expresses the inputs in the "
        "principal-axis frame of each (sub)mesh (`jaxdenoise.frame`), which makes the network "
        "rotation-equivariant by construction."
        + (" `head_sees_normal: true` gives the level-0 head each face's own input normal besides the U-Net's "
           "features (`jaxdenoise.unet.UNetConfig`)." if training["network"].get("head_sees_normal") else "")
        + (" `weight_init: he` scales each layer's initial weights to its width, so that the coarse levels "
           "get gradient from the start."
           if training["network"].get("weight_init") == "he" else "")
        + (f" `filter_blend: {training['network']['filter_blend']}` lets the level-0 head add a learned per-face "
           f"blend of the face's noisy normal and its 1-{training['network']['filter_blend']}-pass neighbourhood "
           "means to its output."
           if training["network"].get("filter_blend") else "")
        + (f" `blend_bilateral: {training['network']['blend_bilateral']}` adds to that blend the face's normal "
           f"after 1-{training['network']['blend_bilateral']} passes of bilateral normal filtering "
           "(`jaxdenoise.blend_bases.bilateral_passes`), which keeps sharp edges that a mean blurs."
           if training["network"].get("blend_bilateral") else ""),
        "- Validation (mean angle of the raw normals on the held-back meshes, degrees, by step): "
        + ", ".join(f"{s}: {v:.2f}" for s, v in provenance["validation_by_step"]) + ".",
        f"- SHA-256 of `model.msgpack`: `{model_sha}`.", "",
        "## Test-set numbers", "",
    ]
    scored = json.loads(QUALITY.read_text()) if QUALITY.is_file() else None
    if scored is not None and not routing.is_current(scored):
        scored = None  # another pipeline's numbers (files, cuts or refinements): never quoted for this one
    if scored is None:
        lines.append("Not yet measured for these weights: run `python -m benchmarks.bench_quality`, then "
                     "`python -m experiments.ship --card`.")
    else:
        scored_refinement = scored.get("refinement", "none")
        refined = scored_refinement != "none"
        lines += [f"From `benchmarks/results/quality.json` ({scored['date'][:10]}, `{scored['command']}`): "
                  f"mean angular error after {scored.get('iterations', 60)} vertex-update iterations"
                  + (f" and the {scored_refinement} refinement of `jaxdenoise.refinement`" if refined else "")
                  + f" (denoise's default{'s' if refined else ''}; each route's own), degrees; fresh noise is 3 draws per "
                  "test mesh and level (the draws the baselines were scored on).", ""]
        lines += bars_table(scored["rows"]) + ["", "Per mesh: `benchmarks/results/quality.md`."]
    lines += ["", "## Limits", "", "- It does not reach the paper's numbers, nor 0.85 times the error of tuned "
              "bilateral normal filtering, the best classic baseline" + _baseline_ratios(scored)
              + ". At n2 its gain over `model.msgpack` alone is the refinement's, working on the middle network's "
              "output: without the refinement that network is level with `model.msgpack` there "
              "(`quality_without_refinement.json`, `experiments/FINDINGS.md`)." + _crease_sentence(),
              "- `model.msgpack`: " + _length_sentence(stages),
              "- Trained on 21 synthetic meshes with Gaussian noise along the normals; scans with other noise "
              "(holes, outliers, depth noise) are outside what it has seen (`benchmarks/results/scans/`)."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("checkpoint", type=Path, nargs="?", help="a training checkpoint to ship")
    parser.add_argument("--card", action="store_true", help="only rewrite the model card")
    parser.add_argument("--stages", type=Path, default=STAGES, help=f"the training stages behind it (default {STAGES})")
    args = parser.parse_args(argv)
    if not args.card:
        if args.checkpoint is None:
            parser.error("give a checkpoint, or --card")
        print(f"wrote {ship(args.checkpoint, args.stages)}")
    (PACKAGE_WEIGHTS / "MODEL_CARD.md").write_text(card())
    print(f"wrote {PACKAGE_WEIGHTS / 'MODEL_CARD.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
