"""What the noise channel (``UNetConfig.noise_channel``) reads on the training meshes.

    python -m benchmarks.bench_noise_channel [--patch-faces 5000]

Training gives the network the estimate of each example's own patch, inference that of the
whole mesh; the channel is only the same input in both if a patch reads what its mesh does. Per
training mesh (``../shared/meshes/synthetic/train``), clean and at the paper's n1 / n2 / n3 (one
fresh draw each, seed fixed; then at 0.5 mean edge lengths and with outliers, a tenth of the
vertices moved by N(0, 1) mean edge lengths) and on its real noisy files: :func:`jaxdenoise.noise_level.noise_channel`
of the whole mesh and of one breadth-first training patch of ``--patch-faces`` faces (the
research arms' size), and their means per level. Writes ``benchmarks/results/noise_channel.json``.
"""

from __future__ import annotations

import argparse
from collections import defaultdict

import numpy as np

from benchmarks.common import meshes_or_say_why, positive_int, write_results
from jaxdenoise import facet_graph, mesh, noise, noise_level, patches
from jaxdenoise.training import examples

LEVELS = ("clean", "n1", "n2", "n3")


def readings(m, patch_faces: int, seed: int = 0) -> list[dict]:
    """Rows of one training mesh: the channel of the whole mesh and of one patch, per input."""
    rng = np.random.default_rng([seed, len(m.faces)])
    ids = None
    if m.n_faces > patch_faces:
        ids = patches.training_patch(facet_graph.facet_graph(m.faces), patch_faces, rng)
    inputs = {level: m.vertices if level == "clean" else
              m.vertices + noise.displacements(m.vertices, m.faces, noise.level_strength(level), rng=rng)
              for level in LEVELS}
    # Beyond the paper's levels, drawn after them so that their draws stay as they were: strong
    # noise, and outliers (a tenth of the vertices, one mean edge length), which a median reads little of.
    inputs["0.5"] = m.vertices + noise.displacements(m.vertices, m.faces, 0.5, rng=rng)
    inputs["impulsive 1.0"] = m.vertices + noise.displacements(m.vertices, m.faces, 1.0, kind="impulsive", rng=rng)
    inputs.update({f"real {level}": vertices for level, vertices in m.noisy.items()})
    rows = []
    open_mesh = bool(mesh.border_faces(m.faces).any())  # as training tells a patch (make_example)
    for name, vertices in inputs.items():
        whole = noise_level.noise_channel(vertices, m.faces)
        part = whole if ids is None else noise_level.noise_channel(*patches.submesh(vertices, m.faces, ids)[:2],
                                                                   open_mesh=open_mesh)
        common = {"unit": "n2 noise", "mesh": m.name, "faces": m.n_faces, "category": m.category, "input": name}
        rows.append({"metric": "noise_channel_whole_mesh", "value": whole, **common})
        rows.append({"metric": "noise_channel_patch", "value": part, "patch_faces": min(patch_faces, m.n_faces),
                     **common})
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--patch-faces", type=positive_int, default=5000)
    args = parser.parse_args(argv)
    root = meshes_or_say_why()
    if root is None:
        return 0
    rows, gaps = [], []
    for m in examples.load_cnr_meshes(root / "synthetic"):
        found = readings(m, args.patch_faces)
        rows += found
        gaps += [abs(whole["value"] - part["value"]) for whole, part in zip(found[0::2], found[1::2])]
        print(m.name, " ".join(f"{r['input']} {r['value']:.2f}" for r in found if r["metric"] == "noise_channel_patch"),
              flush=True)
    by = defaultdict(list)
    for r in rows:
        by[r["metric"], r["input"]].append(r["value"])
    for (metric, name), values in by.items():
        rows.append({"metric": metric, "value": float(np.mean(values)), "unit": "n2 noise", "mesh": "mean",
                     "input": name, "meshes": len(values), "min": float(np.min(values)), "max": float(np.max(values))})
    rows.append({"metric": "noise_channel_patch_minus_whole_abs_max", "value": float(max(gaps)), "unit": "n2 noise",
                 "mesh": "all", "inputs": len(gaps)})
    print(f"largest |patch - whole|: {max(gaps):.3f}")
    print(f"wrote {write_results('noise_channel', rows, {'patch_faces': args.patch_faces})}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
