"""Issue 26's harness (``python -m experiments.research``): the arms' configurations, the example
stream they share, and a tiny run of two arms that writes their rows and resumes."""

import contextlib
import io
import json
from pathlib import Path

import numpy as np
import pytest

from experiments import research
from experiments.configs import get_config
from jaxdenoise.training.checkpoint import init_state
from jaxdenoise.training.examples import ExamplePool, ExampleSource
from jaxdenoise.training.losses import step_arguments


def test_every_arm_builds_its_configuration_and_the_names_are_unique():
    base = research.base_config()
    assert len(set(research.ARM_NAMES)) == len(research.ARMS) and research.ARM_NAMES[0] == "reference"
    assert base.train.network.filter_blend == 0 and base.train.network.frame == "principal_axes"
    assert base.train.network.weight_init == "he" and base.train.init_from is None
    for arm in research.ARMS:
        config = research.arm_config(arm, base)
        for key, value in arm.network.items():
            assert getattr(config.train.network, key) == value
    with pytest.raises(ValueError, match="unknown arm 'wider'"):
        research.arm_named("wider")
    with pytest.raises(ValueError, match="network"):
        research.arm_config(research.Arm("x", "y", train={"network": None}), base)


def test_arms_that_change_the_network_see_the_same_examples_rotations_and_loss_faces():
    from experiments.synthetic import load_data

    base = get_config("test")
    meshes, _ = load_data(base)
    firsts = []
    for name in ("reference", "bilateral_edges", "architecture9", "reference_init_zero_bias", "blend"):
        train = research.arm_config(research.arm_named(name), base).train
        pool = ExamplePool(ExampleSource(meshes, train), train)
        state = init_state(train)
        example = pool.slots[int(state.rng.integers(train.pool_size))]
        firsts.append([np.asarray(a) for a in step_arguments(example, train, state.rng) if hasattr(a, "shape")])
    for other in firsts[1:]:
        assert len(other) == len(firsts[0])
        for a, b in zip(firsts[0], other):
            np.testing.assert_array_equal(a, b)


def test_two_arms_run_write_their_rows_and_a_rerun_continues(tmp_path):
    argv = ["reference", "bilateral_edges", "--base", "test", "--root", str(tmp_path), "--set", "train.steps=2"]
    with contextlib.redirect_stdout(io.StringIO()):
        assert research.main(argv) == 0
    results = tmp_path / "benchmarks" / "results" / "research.json"
    rows = json.loads(results.read_text())["rows"]
    assert {r["arm"] for r in rows} == {"reference", "bilateral_edges"}
    for arm in ("reference", "bilateral_edges"):
        mine = [r for r in rows if r["arm"] == arm]
        assert [r["step"] for r in mine if r["metric"] == "validation_deg"] == [2]
        assert any(r["metric"] == "crease_error_clean_cad_deg" and r["mesh"] == "mean" for r in mine)
        assert all(r["changed"] == research.arm_named(arm).changed for r in mine)
        # The mesh after the vertex update, per draw, then per level and over every draw.
        after = [r for r in mine if r["metric"] == "validation_after_update_deg"]
        draws = [r["value"] for r in after if r["mesh"] != "mean"]
        (every,) = [r["value"] for r in after if r["mesh"] == "mean" and r["level"] == "all"]
        assert draws and all(0 < v < 90 for v in draws) and np.isclose(every, np.mean(draws))
        folder = tmp_path / "experiments" / "checkpoints" / "research" / arm
        assert {"checkpoint.msgpack", "model.msgpack", "history.json", "run.json"} <= {p.name for p in folder.iterdir()}
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert research.main(["reference", "--base", "test", "--root", str(tmp_path), "--set", "train.steps=3"]) == 0
    assert "resuming" in out.getvalue() and "at step 2" in out.getvalue()
    rows = json.loads(results.read_text())["rows"]
    reference = [r for r in rows if r["arm"] == "reference"]
    # The history goes on from the checkpoint; the arm's rows are replaced, not appended to.
    assert [r["step"] for r in reference if r["metric"] == "validation_deg"] == [2, 3]
    assert sum(r["metric"] == "wall_s" for r in reference) == 1
    assert any(r["arm"] == "bilateral_edges" for r in rows)  # the other arm's rows are kept
    run_file = tmp_path / "experiments/checkpoints/research/reference/run.json"
    sessions = json.loads(run_file.read_text())["sessions"]
    assert [(s["from_step"], s["to_step"]) for s in sessions] == [(0, 2), (2, 3)]
    (wall,) = [r for r in reference if r["metric"] == "wall_s"]
    assert (wall["steps"], wall["timed_steps"]) == (3, 3)
    assert wall["value"] == pytest.approx(sum(s["wall_s"] for s in sessions))
    # A session killed after its checkpoint records no time: the wall time then says how many
    # steps it covers, not all of them.
    saved = json.loads(run_file.read_text())
    run_file.write_text(json.dumps({**saved, "sessions": []}))
    with contextlib.redirect_stdout(io.StringIO()):
        assert research.main(["reference", "--base", "test", "--root", str(tmp_path), "--set", "train.steps=4"]) == 0
    (wall,) = [r for r in json.loads(results.read_text())["rows"] if r["arm"] == "reference" and r["metric"] == "wall_s"]
    assert (wall["steps"], wall["timed_steps"]) == (4, 1)


def test_the_cascade_arm_runs_on_the_reference_model_and_weighs_itself_against_the_refinement(tmp_path):
    arm = research.arm_named("cascade")
    train = research.arm_config(arm, get_config("test")).train
    assert Path(train.cascade_from).resolve() == (research.REPO / research.REFERENCE_MODEL).resolve()
    argv = ["cascade", "--base", "test", "--root", str(tmp_path), "--set", "train.steps=2"]
    with contextlib.redirect_stdout(io.StringIO()):
        assert research.main(argv) == 0
    rows = json.loads((tmp_path / "benchmarks" / "results" / "research.json").read_text())["rows"]
    after = [r for r in rows if r["metric"] == "validation_after_update_deg"]
    means = {r["pipeline"]: r["value"] for r in after if r["mesh"] == "mean"}
    assert set(means) == set(research.CASCADE_PIPELINES)
    assert all(0 < v < 90 for v in means.values())
    # One row per validation draw and pipeline, each mean the mean of its rows.
    for name, mean in means.items():
        values = [r["value"] for r in after if r["pipeline"] == name and r["mesh"] != "mean"]
        assert len(values) > 0 and np.isclose(np.mean(values), mean)


def test_a_longer_arm_continues_the_run_of_the_arm_it_names_and_refuses_without_it(tmp_path):
    base = get_config("test")
    short = research.Arm("short", "two steps", train={"steps": 2})
    longer = research.Arm("longer", "the same run to four steps", train={"steps": 4}, continues="short")
    with pytest.raises(FileNotFoundError, match="short.*missing"):
        research.run_arm(longer, base, tmp_path, stream=io.StringIO())
    research.run_arm(short, base, tmp_path, stream=io.StringIO())
    out = io.StringIO()
    rows = research.run_arm(longer, base, tmp_path, stream=out)
    assert "at step 2" in out.getvalue()
    assert [r["step"] for r in rows if r["metric"] == "validation_deg"] == [2, 4]
    sessions = json.loads((tmp_path / "experiments/checkpoints/research/longer/run.json").read_text())["sessions"]
    assert [(s["from_step"], s["to_step"]) for s in sessions] == [(0, 2), (2, 4)]
    # The parent's own files are left as they were.
    parent = json.loads((tmp_path / "experiments/checkpoints/research/short/run.json").read_text())
    assert parent["arm"] == "short" and parent["sessions"][-1]["to_step"] == 2


def test_the_crease_error_is_scored_at_every_validation_step_and_averaged_over_the_second_half(tmp_path):
    base = get_config("test").replace_train(validation_every=2)
    arm = research.Arm("segmented", "four steps in segments of two", train={"steps": 4})
    out = io.StringIO()
    rows = research.run_arm(arm, base, tmp_path, stream=out)
    assert "resuming" not in out.getvalue()  # scored during the one run, at each validation
    by_step = {r["step"]: r["value"] for r in rows if r["metric"] == "crease_error_by_step_deg"}
    assert sorted(by_step) == [2, 4] and all(0 < v < 180 for v in by_step.values())  # a tiny untrained net
    final = next(r["value"] for r in rows if r["metric"] == "crease_error_clean_cad_deg" and r["mesh"] == "mean")
    assert by_step[4] == pytest.approx(final)
    (late,) = [r for r in rows if r["metric"] == "crease_error_late_mean_deg"]
    assert late["steps_averaged"] == [4] and late["value"] == pytest.approx(by_step[4])
    # Kept in run.json, so that a longer run of it adds its steps to these.
    saved = json.loads((tmp_path / "experiments/checkpoints/research/segmented/run.json").read_text())
    assert sorted(saved["creases_by_step"], key=int) == ["2", "4"]
    longer = research.Arm("segmented_6", "on to six", train={"steps": 6}, continues="segmented")
    rows = research.run_arm(longer, base, tmp_path, stream=io.StringIO())
    assert sorted(r["step"] for r in rows if r["metric"] == "crease_error_by_step_deg") == [2, 4, 6]
    (late,) = [r for r in rows if r["metric"] == "crease_error_late_mean_deg"]
    assert late["steps_averaged"] == [4, 6]


def test_an_arm_on_a_decaying_rate_is_scored_at_every_check_of_one_run(tmp_path):
    base = get_config("test").replace_train(validation_every=2)
    arm = research.Arm("cosine", "four steps, cosine", train={"steps": 4, "schedule": "cosine"})
    out = io.StringIO()
    rows = research.run_arm(arm, base, tmp_path, stream=out)
    assert "resuming" not in out.getvalue()
    assert [r["step"] for r in rows if r["metric"] == "crease_error_by_step_deg"] == [2, 4]


def test_a_chamfer_arm_validates_by_its_loss_and_is_scored_after_the_update_in_degrees(tmp_path):
    arm = research.Arm("chamfer", "the Chamfer loss", train={"steps": 2, "loss": "chamfer",
                                                            "chamfer_target": "vertices", "vertex_iterations": 3})
    rows = research.run_arm(arm, get_config("test"), tmp_path, stream=io.StringIO())
    validation = [r for r in rows if r["metric"].startswith("validation_") and "after" not in r["metric"]]
    assert validation and {(r["metric"], r["unit"]) for r in validation} == {("validation_chamfer", "bbox_diagonal")}
    after = [r for r in rows if r["metric"] == "validation_after_update_deg" and r["mesh"] == "mean"]
    assert after and all(r["unit"] == "deg" and 0 < r["value"] < 90 for r in after)
