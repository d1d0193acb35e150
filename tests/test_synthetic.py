"""``experiments.synthetic`` and ``experiments.evaluation`` (moved unchanged from the former
tests/test_train.py, with the library names of jaxdenoise.training)."""

import json

import numpy as np
import trimesh

from jaxdenoise import noise
from jaxdenoise.training import training_mesh


def test_experiment_runs_end_to_end_on_the_test_config(tmp_path):
    from experiments import synthetic
    from experiments.configs import get_config

    # No held-back mesh: one forward program fewer to compile (validation is not tested here).
    config = get_config("test").replace(validation_meshes=0).replace_train(steps=2)
    out = synthetic.train_and_evaluate(config, tmp_path)
    for key in ("json", "markdown", "plot"):
        assert out["paths"][key].is_file()
    report = json.loads(out["paths"]["json"].read_text())
    methods = {r["method"] for r in report["rows"]}
    assert {"noisy", "laplacian", "network (raw normals)", "network + vertex update",
            "network + vertex update + refinement"} <= methods
    assert set(report["summary"]["by_category"]) and set(report["summary"]["by_level"]) == {"n2"}
    assert (tmp_path / "checkpoint.msgpack").is_file() and (tmp_path / "model.msgpack").is_file()
    assert out["paths"]["plot"].read_text().startswith("<svg")


def test_test_cases_use_the_real_noisy_file_only_for_cnr_noise():
    from experiments import evaluation

    sphere = trimesh.creation.icosphere(3)
    real = trimesh.Trimesh(sphere.vertices * 1.01, sphere.faces, process=False)
    m = training_mesh("ico", sphere, {"n2": real})
    # The same rule as for training examples: the real file only for CNR's own model.
    (normal,) = evaluation.cases_from_meshes([m], ["n2"])
    (smooth,) = evaluation.cases_from_meshes([m], ["n2"], kind="smooth")
    assert normal.source == "real" and smooth.source == "fresh"
    offset = smooth.noisy.vertices - sphere.vertices
    along = np.einsum("ij,ij->i", offset, noise.vertex_normals(np.asarray(sphere.vertices), np.asarray(sphere.faces)))
    edges = np.asarray(sphere.edges_unique)
    assert np.corrcoef(along[edges[:, 0]], along[edges[:, 1]])[0, 1] > 0.8  # neighbours move together
