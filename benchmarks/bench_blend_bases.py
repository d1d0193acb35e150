"""What the blending head could reach, against what the models reach, next to creases and away.

    python -m benchmarks.bench_blend_bases [--meshes cad,casting] [--models PATH ...] [--levels n1,n2,n3,0.45]

A head with ``UNetConfig.head_output="blend"`` can only weigh its bases: the noisy normal, its
1..K-pass neighbourhood means and 1..B bilateral passes (:func:`jaxdenoise.blend_bases.blending_normals`).
Where such a network does worse than another, this tells whether the bases lack a good normal (the
per-face best basis, an oracle no head can beat) or the head fails to pick it. Per training mesh
(default: the held-back CAD meshes cad and casting, so no test mesh is looked at) and level (one
fresh draw each, seed fixed, the whole mesh): each basis alone, with means up to 8 passes and
bilateral passes up to 10; the oracle over the bases of ``filter_blend=4, blend_bilateral=5``
(the research arms') and over all of them; then each model's raw normals
(:func:`jaxdenoise.pipeline.predict_normals`), and for a model with the noise channel also told the
input's estimated noise times each of ``--channel-scales`` (is what it does at a level wrong, or
what it reads?). Every row is a mean angle in degrees against the
clean normals over all faces, the faces next to a crease (a facet-graph neighbour's clean normal
over 30 degrees away, as the research arms' crease error) and the others. Writes
``benchmarks/results/blend_bases.json``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import jax.numpy as jnp
import numpy as np

from benchmarks.common import meshes_or_say_why, subset, write_results
from benchmarks.quality_bars import model_and_about
from experiments import evaluation
from jaxdenoise import blend_bases, features, graph, mesh, metrics, noise, noise_level, pipeline, unet
from jaxdenoise.datasets import CNRDataset
from jaxdenoise.facet_graph import facet_graph
from jaxdenoise.training import examples

MEANS, BILATERAL = 8, 10  # the widest bases measured
ARMS_MEANS, ARMS_BILATERAL = 4, 5  # the research arms' and the bundled model's
DEFAULT_MODELS = ("jaxdenoise/weights/model.msgpack",
                  "experiments/checkpoints/research/blend_only_clean_noise_20k/model.msgpack")


def basis_names() -> list[str]:
    return (["noisy"] + [f"mean{k}" for k in range(1, MEANS + 1)]
            + [f"bilateral{k}" for k in range(1, BILATERAL + 1)])


def basis_errors(vertices: np.ndarray, faces: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """``[n_face, bases]``: each face's angle (degrees) from ``truth`` of every basis of
    :func:`basis_names`, in the order of ``faces``, as the network's head computes them."""
    inputs = features.network_inputs(vertices, faces)
    config = unet.UNetConfig(filter_blend=MEANS, blend_bilateral=BILATERAL)
    level0 = graph.to_device(inputs.hierarchy.graphs[0])
    bases = np.asarray(blend_bases.blending_normals(jnp.asarray(inputs.features), level0, config))[:len(faces)]
    errors = np.empty((len(faces), bases.shape[1]))
    errors[inputs.order] = np.stack([metrics.angular_errors_of_normals(bases[:, k], truth[inputs.order])
                                     for k in range(bases.shape[1])], axis=1)
    return errors


def parts(errors: np.ndarray, near: np.ndarray) -> dict[str, float]:
    return {"all": float(errors.mean()), "near": float(errors[near].mean()) if near.any() else float("nan"),
            "away": float(errors[~near].mean())}


def level_of(text: str) -> str | float:
    """``"n1"``-``"n3"``, or a noise strength in mean edge lengths."""
    if text in noise.LEVELS:
        return text
    try:
        strength = float(text)
    except ValueError:
        strength = float("nan")
    if not (np.isfinite(strength) and strength > 0):
        raise ValueError(f"level {text!r}: n1, n2, n3 or a strength above 0 in mean edge lengths")
    return strength


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--meshes", default="cad,casting", help="training meshes, comma-separated")
    parser.add_argument("--models", nargs="+", default=list(DEFAULT_MODELS))
    parser.add_argument("--levels", default="n1,n2,n3,0.45", help="n1-n3 or a strength in mean edge lengths")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--channel-scales", default="0.5,0.8,1.25,1.6",
                        help="factors on the noise estimate a noise-channel model is told, comma-separated")
    args = parser.parse_args(argv)
    try:
        levels = [level_of(text) for text in args.levels.split(",")]
    except ValueError as error:
        parser.error(f"--levels: {error}")
    try:
        scales = [float(text) for text in args.channel_scales.split(",")]
    except ValueError:
        scales = [float("nan")]
    if not all(np.isfinite(x) and x >= 0 for x in scales):
        parser.error(f"--channel-scales: factors of at least 0, comma-separated, got {args.channel_scales!r}")
    root = meshes_or_say_why()
    if root is None:
        return 0
    try:
        names = subset(args.meshes, CNRDataset(root / "synthetic", "train").originals, "--meshes")
    except ValueError as error:
        parser.error(str(error))
    if missing := [path for path in args.models if not Path(path).is_file()]:
        parser.error(f"--models: no file at {', '.join(missing)}")
    models = {path: model_and_about(Path(path)) for path in args.models}
    names_of_bases = basis_names()
    arms_set = list(range(1 + ARMS_MEANS)) + list(range(1 + MEANS, 1 + MEANS + ARMS_BILATERAL))
    rows = []
    for m in examples.load_cnr_meshes(root / "synthetic", names=names):
        truth = mesh.face_normals_and_areas(m.vertices, m.faces)[0]
        g = facet_graph(m.faces, kind="extended")
        near = metrics.crease_angles(truth, np.asarray(g.senders), np.asarray(g.receivers)) > evaluation.CREASE_DEGREES
        for level in levels:
            noisy = noise.add_noise((m.vertices, m.faces), level, seed=args.seed)
            prepared = mesh.prepare(noisy)
            common = {"unit": "deg", "mesh": m.name, "faces": m.n_faces, "crease_faces": int(near.sum()),
                      "level": level}
            errors = basis_errors(prepared.vertices, prepared.faces, truth)
            found = {name: parts(errors[:, k], near) for k, name in enumerate(names_of_bases)}
            found["oracle of the arms' bases"] = parts(errors[:, arms_set].min(axis=1), near)
            found["oracle of all bases"] = parts(errors.min(axis=1), near)
            for name, split in found.items():
                rows += [{"metric": f"basis_{part}_deg", "basis": name, "value": value, **common}
                         for part, value in split.items()]
            sigma = noise_level.noise_sigma(prepared.vertices, prepared.faces)
            for path, (params, config, about) in models.items():
                for scale in [1.0] + (scales if config.noise_channel else []):
                    predicted = pipeline.predict_normals(prepared, params, config, sigma=sigma * scale)
                    split = parts(metrics.angular_errors_of_normals(predicted, truth), near)
                    rows += [{"metric": f"model_{part}_deg", "model": path, "sha256": about["sha256"],
                              "channel_scale": scale, "value": value, **common} for part, value in split.items()]
                    print(f"{m.name} {level} {path} (noise told x{scale}): all {split['all']:.2f} "
                          f"near {split['near']:.2f} away {split['away']:.2f}", flush=True)
            best = min(names_of_bases, key=lambda name: found[name]["all"])
            print(f"{m.name} {level}: best basis {best} {found[best]['all']:.2f} (near {found[best]['near']:.2f}), "
                  f"oracle {found['oracle of all bases']['all']:.2f}", flush=True)
    extra = {'levels': [str(v) for v in levels], 'seed': args.seed, 'channel_scales': scales}
    print(f"wrote {write_results('blend_bases', rows, extra)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
