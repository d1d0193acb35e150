"""How much signal reaches each level of the U-Net, and how much gradient comes back.

    python -m benchmarks.bench_signal [--models PATH ...] [--mesh part_Lp]

One fresh n1 draw of a ``synthetic/test`` mesh (``bench_baselines``' seed). For each network --
freshly initialised as the reference does (every weight N(0, 0.05)), freshly initialised to each
layer's width (``UNetConfig(weight_init="he")``), and any trained model given -- this records

- the root mean square of every convolution's output over the real nodes of its level
  (``UNetConfig.taps``): at 0.05 each layer shrinks the signal, so the coarse levels see little;
- for the angle loss against the clean normals (4,000 faces), the root mean square of the
  gradient of every convolution's ``W``, relative to the first layer's.

A U-Net whose coarse levels get 1e-5 of the first layer's gradient trains as its two level-0
convolutions alone: a two-ring filter. For each trained model it also records, on one n1 draw
of every test mesh, the raw-normal error with and without the coarse path (``up0``'s weights and
bias set to zero, so that level 0 sees nothing from levels 1 and 2): how much the model uses it.
Writes ``benchmarks/results/signal.json``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from benchmarks.bench_quality import load_any, model_sha256
from benchmarks.common import meshes_or_say_why, write_results
from jaxdenoise import graph, mesh, metrics, pipeline, train, unet
from jaxdenoise.datasets import CNRDataset

LEVEL_OF = {"down0": 0, "down1": 1, "bottom0": 2, "bottom1": 2, "up1": 1, "fuse1": 1, "up0": 0, "fuse0": 0}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--models", type=Path, nargs="*", default=[], help="trained model files or checkpoints")
    parser.add_argument("--mesh", default="part_Lp")
    args = parser.parse_args(argv)
    root = meshes_or_say_why()
    if root is None:
        return 0
    test = CNRDataset(root / "synthetic", "test")
    pair = next(iter(test.fresh_pairs("n1", seed=2000, draws=1, names=[args.mesh])))
    prepared = mesh.prepare(pair.noisy)
    truth = mesh.face_normals_and_areas(np.asarray(pair.original.vertices), np.asarray(pair.original.faces))[0]
    networks = []
    for init in unet.WEIGHT_INITS:
        config = unet.UNetConfig(frame="principal_axes", weight_init=init)
        networks.append((unet.init_params(jax.random.key(0), config), config, f"fresh, weight_init={init}", None))
    for path in args.models:
        params, config, described = load_any(path)
        networks.append((params, config, described, model_sha256(path)))
    rows = []
    rng = np.random.default_rng(0)
    inputs_of = {}  # the hierarchy and features once per prefilter, not once per network
    for params, config, described, sha in networks:
        if config.prefilter not in inputs_of:
            inputs_of[config.prefilter] = pipeline.network_inputs(prepared.vertices, prepared.faces,
                                                                  prefilter=config.prefilter)
        inputs = inputs_of[config.prefilter]
        hierarchy = graph.to_device(inputs.hierarchy)
        features = jnp.asarray(inputs.features)
        taps: dict = {}
        unet.apply(params, features, hierarchy, config, taps=taps)
        targets = np.zeros((features.shape[0], 3), np.float32)
        targets[: prepared.n_faces] = truth[inputs.order]
        chosen = rng.choice(prepared.n_faces, size=min(4000, prepared.n_faces), replace=False).astype(np.int32)
        grads = jax.grad(train.loss_fn)(params, features, hierarchy, jnp.eye(3), jnp.asarray(chosen),
                                        jnp.asarray(targets[chosen]), jnp.ones(len(chosen)), config)
        first = float(jnp.sqrt(jnp.mean(grads["down0"]["W"] ** 2)))
        common = {"mesh": args.mesh, "faces": prepared.n_faces, "level": "n1", "model": described, "sha256": sha}
        line = f"{described}:"
        for name, output in taps.items():
            mask = np.asarray(hierarchy.graphs[LEVEL_OF[name]].node_mask)
            rms = float(np.sqrt(np.mean(np.asarray(output)[mask] ** 2)))
            relative = float(jnp.sqrt(jnp.mean(grads[name]["W"] ** 2))) / first
            rows.append({"metric": "output_rms", "value": rms, "unit": "1", "layer": name,
                         "graph_level": LEVEL_OF[name], **common})
            rows.append({"metric": "weight_gradient_rms_relative_to_down0", "value": relative, "unit": "1",
                         "layer": name, "graph_level": LEVEL_OF[name], **common})
            line += f"  {name} {rms:.1e} (grad {relative:.0e})"
        print(line, flush=True)
    for params, config, described, sha in networks:
        if sha is None:
            continue  # fresh networks: nothing learnt to cut
        cut = {**params, "up0": {k: jnp.zeros_like(v) for k, v in params["up0"].items()}}
        for name in sorted(test.originals):
            case = next(iter(test.fresh_pairs("n1", seed=2000, draws=1, names=[name])))
            truth = mesh.face_normals_and_areas(np.asarray(case.original.vertices), np.asarray(case.original.faces))[0]
            given = mesh.prepare(case.noisy)
            errors = {label: float(metrics.angular_errors_of_normals(
                pipeline.predict_normals(given, p, config), truth).mean()) for label, p in (("whole", params), ("cut", cut))}
            for label, value in errors.items():
                rows.append({"metric": f"angular_error_raw_normals_{label}", "value": value, "unit": "deg",
                             "mesh": name, "faces": given.n_faces, "level": "n1", "model": described, "sha256": sha})
            print(f"{described}: {name:12s} n1 raw normals {errors['whole']:.2f}, coarse path cut {errors['cut']:.2f}",
                  flush=True)
    plain = inputs_of["none"].features[: prepared.n_faces]  # the fresh networks' inputs: normal and barycentre
    path = write_results("signal", rows, {"input_rms": float(np.sqrt(np.mean(plain ** 2)))})
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
