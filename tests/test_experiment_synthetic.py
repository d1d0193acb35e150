"""The main job (``python -m experiments.synthetic``) as a user meets it: what it says first,
the files it writes and lists last, the bundled model scored beside the trained network, the
config it saves, and the options it refuses before any work."""

import contextlib
import io
import json
from pathlib import Path

import pytest

from experiments import evaluation, synthetic
from experiments.configs import experiment_config_from_dict, get_config

LISTED = {"config.json", "checkpoint.msgpack", "model.msgpack", "results.json", "results.md", "results.svg"}
# No held-back mesh: one forward program fewer to compile (validation is not what is tested).
ARGV = ["--config", "test", "--set", "validation_meshes=0"]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """One end-to-end run of the test config through ``main``: (work folder, printed lines)."""
    workdir = tmp_path_factory.mktemp("synthetic")
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        status = synthetic.main(ARGV + ["--workdir", str(workdir)])
    assert status == 0
    return workdir, out.getvalue().splitlines()


def test_the_first_lines_say_what_runs_and_estimate_how_long_without_dumping_the_config(run):
    workdir, lines = run
    assert lines[0].startswith("This run trains a network for 4 steps")
    opening = " ".join(lines[:8])
    assert "bundled model" in opening and "laplacian" in opening and "n2" in opening
    assert "Estimated time on this machine: about" in opening and "an estimate" in opening
    assert "config.json" in opening
    assert all(len(line) <= 100 for line in lines[:6] if str(workdir) not in line), "the opening fits a terminal"
    assert not any(line.lstrip().startswith("{") for line in lines), "no JSON on stdout"


def test_the_last_lines_list_every_file_written_and_nothing_else_was_written(run):
    workdir, lines = run
    header = max(i for i, line in enumerate(lines) if line == "Files written:")
    listed = [Path(line.strip()) for line in lines[header + 1:]]
    assert {p.name for p in listed} == LISTED and len(listed) == len(LISTED)
    assert all(p.is_file() and p.parent == workdir for p in listed)
    assert {p.name for p in workdir.iterdir()} == LISTED


def test_the_bundled_model_is_scored_on_every_test_case_beside_the_trained_network(run):
    workdir, lines = run
    report = json.loads((workdir / "results.json").read_text())
    cases = {(r["mesh"], r["level"]) for r in report["rows"]}
    for method in evaluation.BUNDLED_METHODS + evaluation.NETWORK_METHODS + ("noisy", "laplacian"):
        scored = {(r["mesh"], r["level"]) for r in report["rows"] if r["method"] == method}
        assert scored == cases, method
        assert method in report["summary"]["overall"]
    assert report["bundled_model"]["steps"] == synthetic.bundled_steps() == 42_000
    # The printed table: a title with the unit, then one line per method.
    title = next(i for i, line in enumerate(lines) if line.startswith(evaluation.TITLE))
    table = [line for line in lines[title + 1:] if line.startswith("| ")]
    assert [line.split("|")[1].strip() for line in table[1:]] == list(report["summary"]["overall"])
    markdown = (workdir / "results.md").read_text()
    assert markdown.startswith(f"# {evaluation.TITLE}") and "bundled model (paper pipeline)" in markdown
    assert "the bundled model was trained for 42,000 steps" in markdown


def test_config_json_round_trips_to_the_config_that_ran(run):
    workdir, _ = run
    saved = experiment_config_from_dict(json.loads((workdir / "config.json").read_text()))
    config, _, _, _ = synthetic.parse_args(ARGV)
    assert saved == config
    assert saved.validation_meshes == 0 and saved.train.steps == 4


def _rows(errors: dict) -> list[dict]:
    """Rows of two cases (categories a and b at level n1) from ``{method: (error a, error b)}``."""
    return [{"mesh": f"m{i}", "category": cat, "level": "n1", "source": "fresh", "faces": 10, "method": m,
             "angular_error": e[i], "seconds": 0.0}
            for i, cat in enumerate("ab") for m, e in errors.items()]


def test_the_comparison_is_computed_from_the_rows():
    rows = _rows({"noisy": (20.0, 20.0), "bilateral": (2.0, 3.0), "laplacian": (5.0, 5.0),
                  evaluation.UPDATED: (6.0, 7.0), evaluation.BUNDLED_DEFAULTS: (1.0, 4.0)})
    text = evaluation.comparison(rows, evaluation.summarise(rows), 600, 300.0, 42_000)
    assert "600 steps (5.0 minutes" in text and "42,000 steps" in text
    assert "tuned bilateral (the best baseline) scores 2.50 degrees" in text
    assert "the trained network beats tuned bilateral on 0 of 2 cases (on no category or level mean)" in text.lower()
    assert "the bundled model beats tuned bilateral on 1 of 2 cases (category a)" in text
    # Swap the bundled model's errors: the sentence follows the numbers.
    swapped = _rows({"noisy": (20.0, 20.0), "bilateral": (2.0, 3.0), evaluation.UPDATED: (6.0, 7.0),
                     evaluation.BUNDLED_DEFAULTS: (4.0, 1.0)})
    assert "on 1 of 2 cases (category b)" in evaluation.comparison(swapped, evaluation.summarise(swapped), 600, 300.0)


def test_the_time_estimate_grows_with_the_steps_and_the_test_faces():
    config = get_config("default")
    base = evaluation.estimate_seconds(config, [20_000] * 8, [8_000] * 6, ["bilateral"])
    longer = evaluation.estimate_seconds(config.replace_train(steps=1_200), [20_000] * 8, [8_000] * 6, ["bilateral"])
    bigger = evaluation.estimate_seconds(config, [20_000] * 8, [16_000] * 6, ["bilateral"])
    assert base["total"] == pytest.approx(base["train"] + base["evaluate"]) and base["train"] > 0
    assert longer["train"] > 1.9 * base["train"] - 20 and longer["evaluate"] == base["evaluate"]
    assert bigger["evaluate"] > base["evaluate"] and bigger["train"] == base["train"]


@pytest.mark.parametrize("argv, message", [
    (["--steps", "0"], "steps must be a whole number >= 1, got 0"),
    (["--levels", "n7"], "unknown test level 'n7'; allowed: n1, n2, n3"),
    (["--baselines", "nope"], "unknown baseline 'nope'; allowed: bilateral"),
    (["--data", "/no/such/folder"], "--data /no/such/folder: no such folder"),
    (["--set", "train.steps=many"], "not a value of type int"),
    (["--set", "nope=1"], "has no field 'nope'"),
    (["--set", "train.levels=n9"], "unknown training level 'n9'"),
    (["--patch-faces", "10"], "patch_faces must be >= 100"),
    (["--steps", "lots"], "invalid int value"),
])
def test_bad_options_are_refused_in_one_line_with_status_2_before_any_work(argv, message, tmp_path, capsys,
                                                                           monkeypatch):
    def no_work(*args, **kwargs):
        raise AssertionError("work started before the options were checked")

    monkeypatch.setattr(synthetic, "load_data", no_work)
    monkeypatch.setattr(synthetic.training, "train", no_work)
    with pytest.raises(SystemExit) as exit_info:
        synthetic.main(["--config", "test", "--workdir", str(tmp_path / "work")] + argv)
    assert exit_info.value.code == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.count("\n") == 1 and message in captured.err
    assert not (tmp_path / "work").exists()


def _names(meshes):
    return [m.name for m in meshes]


def test_one_process_loads_what_it_always_loaded_and_each_of_two_only_its_share(monkeypatch):
    config = get_config("test").replace(procedural_train=5, validation_meshes=1)
    train_meshes, _ = synthetic.load_data(config)
    fit, held = synthetic.training.split_validation(train_meshes, 1, config.train.seed)
    alone = synthetic.load_share(config, 0, 1)
    assert _names(alone.fit) == _names(fit) and _names(alone.held_back) == _names(held) and alone.n_fit == 4
    for a, b in zip(alone.fit + alone.held_back, fit + held):
        assert (a.vertices == b.vertices).all() and (a.faces == b.faces).all()
    built = []
    real_build = synthetic.procedural.procedural_mesh
    monkeypatch.setattr(synthetic.procedural, "procedural_mesh", lambda *a, **k: built.append(a) or real_build(*a, **k))
    shares = [synthetic.load_share(config, p, 2) for p in range(2)]
    assert [_names(s.fit) for s in shares] == [_names(fit)[0::2], _names(fit)[1::2]]
    assert _names(shares[0].held_back) == _names(held) and shares[1].held_back == []
    assert len(built) == 2 + 1 + 2  # process 0: its two and the held-back one; process 1: its two
    with pytest.raises(ValueError, match="4 training meshes cannot give each of 5 processes one"):
        synthetic.load_share(config, 0, 5)


def test_a_cnr_share_reads_only_its_files(tmp_path, monkeypatch):
    import trimesh

    from jaxdenoise.io import save_mesh

    for split in ("train", "test"):
        (tmp_path / split / "original").mkdir(parents=True)
    for i in range(3):
        save_mesh(trimesh.creation.icosphere(1).apply_scale(1 + i), tmp_path / f"train/original/m{i}.obj")
    config = get_config("test").replace(data=str(tmp_path), validation_meshes=0)
    read = []
    real_load = synthetic.training.load_cnr_meshes
    monkeypatch.setattr(synthetic.training, "load_cnr_meshes", lambda root, names=None: read.append(names) or
                        real_load(root, names))
    shares = [synthetic.load_share(config, p, 2) for p in range(2)]
    assert [_names(s.fit) for s in shares] == [["m0", "m2"], ["m1"]] and read == [["m0", "m2"], ["m1"]]
    assert shares[1].fit[0].vertices.max() == pytest.approx(2.0)


def test_a_cascade_run_says_what_its_examples_go_through_and_that_its_estimate_leaves_that_out():
    config = get_config("cascade")
    text = synthetic.describe(config, evaluate=False)
    assert f"first denoised by the network of {config.train.cascade_from}" in text
    assert "first denoised" not in synthetic.describe(get_config("scans"), evaluate=False)
    estimate = {"train": 240.0, "evaluate": 0.0, "total": 240.0}
    assert synthetic.estimate_line(estimate, False, cascade=True).endswith("which it leaves out.")
    assert synthetic.estimate_line(estimate, False).endswith("on a loaded machine.")
