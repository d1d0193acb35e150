"""The model card states what the committed files say: steps and validations from the stages,
crease errors from clean_input.json only for the very weights it describes."""

import json

import numpy as np
from flax import serialization

from experiments import ship
from jaxdenoise import unet, weights


def test_length_sentence_sums_the_stages_and_reads_each_last_validation(tmp_path):
    stages = []
    for i, (steps, values) in enumerate([(2000, [9.9, 9.5]), (1500, [9.3, 9.1])]):
        history = tmp_path / f"history{i}.json"
        entries = [{"step": 500 * (k + 1), "loss": 1.0, "validation": v} for k, v in enumerate(values)] + [{"step": 9, "loss": 1.0}]
        history.write_text(json.dumps({"steps": steps, "history": entries}))
        stages.append({"steps": steps, "history": str(history)})
    sentence = ship._length_sentence(stages)
    assert "3,500 steps from scratch" in sentence and "stages of 2,000, 1,500" in sentence
    assert "validation 9.50, 9.10 degrees at their ends" in sentence
    assert sentence.startswith("It is a short run")
    longer = stages + [{"steps": 17_000, "history": stages[1]["history"]}]
    assert ship._length_sentence(longer).startswith("It has 20,500 steps from scratch: past the reference's default")
    stages[1]["history"] = str(tmp_path / "missing.json")
    assert "at their ends" not in ship._length_sentence(stages)


def test_crease_sentence_only_for_rows_of_the_pipeline_shipped_now(tmp_path, monkeypatch):
    now = {"sha256": ship.routing.hashes(), "routes": ship.routing.described()}
    other_file = {**now, "sha256": {**now["sha256"], weights.BUNDLED: "0" * 64}}
    other_rule = {**now, "routes": [dict(now["routes"][0], adaptive=None), *now["routes"][1:]]}

    def sentence(records):
        # As bench_clean_input writes it: each model once in "models", its hash on each row.
        rows = []
        for record, base in zip(records, (10.0, 20.0)):
            for k, name in enumerate(ship.CAD_MESHES):
                rows += [{"metric": "angular_error_raw_normals_clean_input_near_creases", "value": base + k,
                          "mesh": name, "sha256": record["sha256"]},
                         {"metric": "angular_error_raw_normals_clean_input_away_from_creases", "value": base / 10 + k,
                          "mesh": name, "sha256": record["sha256"]}]
        path = tmp_path / "clean_input.json"
        path.write_text(json.dumps({"models": records, "rows": rows}))
        monkeypatch.setattr(ship, "CLEAN_INPUT", path)
        return ship._crease_sentence()

    assert "10.0-12.0 degrees off on the faces next to a crease and 1.0-3.0" in sentence([now, other_file])
    assert "20.0-22.0 degrees off" in sentence([other_file, now])
    # Never another pipeline's numbers: another file, or the same files with another refinement.
    assert sentence([other_file]) == "" and sentence([other_rule]) == ""


def test_shipping_keeps_the_scored_model_file_when_it_holds_these_weights(tmp_path):
    network = unet.UNetConfig(widths=(4, 4, 4), head_width=8)
    params = {"down0": {"w": np.arange(6.0).reshape(2, 3)}, "head": {"b": np.ones(3)}}
    checkpoint = tmp_path / "checkpoint.msgpack"
    # A file as an older writer left it: the same numbers, with a network option retired since.
    payload = serialization.msgpack_restore(weights.model_to_bytes(params, network))
    payload["config"]["frame_rings"] = 1
    scored = serialization.msgpack_serialize(payload)
    (tmp_path / "model.msgpack").write_bytes(scored)
    assert scored != weights.model_to_bytes(params, network)
    assert ship.model_bytes(checkpoint, params, network) == scored
    # Other numbers, or another network: a fresh file of the checkpoint's own weights.
    changed = {"down0": {"w": params["down0"]["w"] + 1e-6}, "head": params["head"]}
    assert ship.model_bytes(checkpoint, changed, network) == weights.model_to_bytes(changed, network)
    wider = unet.UNetConfig(widths=(4, 4, 8), head_width=8)
    assert ship.model_bytes(checkpoint, params, wider) == weights.model_to_bytes(params, wider)
    (tmp_path / "model.msgpack").write_bytes(b"not a model")
    assert ship.model_bytes(checkpoint, params, network) == weights.model_to_bytes(params, network)


def test_each_route_network_is_its_source_model_file_byte_for_byte():
    root = ship.CHECKPOINTS.parent.parent
    for name, (source, _) in ship.ROUTE_SOURCES.items():
        assert (ship.PACKAGE_WEIGHTS / name).read_bytes() == (root / source).read_bytes(), name
    shipped = {name for route in ship.routing.ROUTES for name in route.files}
    # Every route's file has a source; the bundled network is shipped whether or not a route runs it.
    assert shipped - {weights.BUNDLED} == set(ship.ROUTE_SOURCES) and (ship.PACKAGE_WEIGHTS / weights.BUNDLED).is_file()


def test_the_card_names_every_route_and_quotes_scores_only_for_these_files(tmp_path, monkeypatch):
    text = ship.card()
    for route in ship.routing.ROUTES:
        assert f"| {route.name} |" in text
    for name, sha in ship.routing.hashes().items():
        assert f"`{name}`" in text and sha in text
    scored = json.loads(ship.QUALITY.read_text())
    other = tmp_path / "quality.json"
    other.write_text(json.dumps({**scored, "sha256": {**scored["sha256"], weights.BUNDLED: "0" * 64}}))
    monkeypatch.setattr(ship, "QUALITY", other)
    assert "Not yet measured for these weights" in ship.card()
    # The same files under another refinement are another pipeline too.
    routes = [dict(route, adaptive=None) for route in scored["routes"]]
    other.write_text(json.dumps({**scored, "routes": routes}))
    assert "Not yet measured for these weights" in ship.card()
