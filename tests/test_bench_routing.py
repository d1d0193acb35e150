"""bench_routing: each draw takes exactly one model's error, chosen by its noise reading, and a
levels file that cannot be routed is refused by name."""

import argparse
import json

import pytest

from benchmarks import bench_routing

LOW, HIGH = ("a/model.msgpack", 2), ("b/model.msgpack", 1)


def _rows():
    """Two meshes at two levels; the low model is better at n1, the high one at n3."""
    values = {("m", "n1"): (1.0, 2.0, 0.4), ("k", "n1"): (3.0, 5.0, 0.5),
              ("m", "n3"): (9.0, 6.0, 1.3), ("k", "n3"): (8.0, 4.0, 0.9)}
    rows = []
    for (mesh, level), (low, high, reading) in values.items():
        rows.append({"metric": "validation_raw_deg", "model": LOW[0], "passes": LOW[1], "mesh": mesh, "level": level,
                     "value": low, "noise_reading": 0.0})
        rows.append({"metric": "validation_raw_deg", "model": HIGH[0], "passes": HIGH[1], "mesh": mesh, "level": level,
                     "value": high})
        # Rows of another pass count and the means must not be taken for the draws, nor the reading
        # of a second pass (of what the first made of the draw) for the draw's.
        rows.append({"metric": "validation_raw_deg", "model": LOW[0], "passes": 1, "mesh": mesh, "level": level,
                     "value": 100.0, "noise_reading": reading})
        rows.append({"metric": "validation_raw_deg", "model": HIGH[0], "passes": 2, "mesh": mesh, "level": level,
                     "value": 100.0, "noise_reading": 0.0})
    rows.append({"metric": "validation_raw_deg", "model": LOW[0], "passes": LOW[1], "mesh": "mean", "level": "n1",
                 "value": 100.0})
    return rows


def test_routing_takes_the_low_model_below_the_threshold_and_the_high_one_elsewhere():
    draws = bench_routing.draws_of(_rows(), LOW, HIGH)
    assert draws["k", "n3"] == (8.0, 4.0, 0.9)
    assert bench_routing.route(draws, 0.0) == {"n1": (3.5, 0, 2), "n3": (5.0, 0, 2)}  # all high
    assert bench_routing.route(draws, 10.0) == {"n1": (2.0, 2, 2), "n3": (8.5, 2, 2)}  # all low
    # Between the readings: k's n3 draw (0.9) goes low, m's (1.3) stays high; n1 all low.
    assert bench_routing.route(draws, 1.0) == {"n1": (2.0, 2, 2), "n3": (7.0, 1, 2)}  # (8 + 6) / 2
    # A reading equal to the threshold is not below it.
    assert bench_routing.route(draws, 0.5)["n1"] == (3.0, 1, 2)


def test_after_the_update_the_draws_take_those_rows_and_keep_the_first_pass_reading():
    # The after-update rows carry no reading: the draw's reading is still its first-pass raw row's.
    after = [{**{k: v for k, v in r.items() if k != "noise_reading"}, "metric": bench_routing.AFTER_UPDATE,
              "value": r["value"] + 0.5} for r in _rows()]
    draws = bench_routing.draws_of(_rows() + after, LOW, HIGH, bench_routing.AFTER_UPDATE)
    assert draws["k", "n3"] == (8.5, 4.5, 0.9)
    with pytest.raises(ValueError, match="validation_after_update_deg"):
        bench_routing.draws_of(_rows(), LOW, HIGH, bench_routing.AFTER_UPDATE)


def test_a_file_without_a_model_or_a_reading_is_refused_by_name():
    rows = [r for r in _rows() if not (r["model"] == HIGH[0] and r["mesh"] == "k" and r["level"] == "n3")]
    with pytest.raises(ValueError, match="b/model.msgpack at 1 pass.*k n3"):
        bench_routing.draws_of(rows, LOW, HIGH)
    unread = [{k: v for k, v in r.items() if k != "noise_reading"} if r["passes"] == 1 else r for r in _rows()]
    with pytest.raises(ValueError, match="no noise reading for"):
        bench_routing.draws_of(unread, LOW, HIGH)


def test_model_labels_passes_and_thresholds_parse_or_are_refused():
    assert bench_routing.model_and_passes("a/model.msgpackx2") == ("a/model.msgpack", 2)
    assert bench_routing.model_and_passes("experiments/x/model.msgpack") == ("experiments/x/model.msgpack", 1)
    assert bench_routing.thresholds("0.5, 1") == [0.5, 1.0]
    with pytest.raises(argparse.ArgumentTypeError):
        bench_routing.model_and_passes("a/model.msgpackx3")
    for bad in ("", "-1", "one", "nan"):
        with pytest.raises(argparse.ArgumentTypeError):
            bench_routing.thresholds(bad)


def _case_rows(error_at: dict, readings: dict) -> list[dict]:
    """A bench_quality file's per-case rows: one fresh n1 draw each of two meshes, a real pair."""
    rows = []
    for (source, mesh, level, draw), error in error_at.items():
        common = {"source": source, "mesh": mesh, "level": level, "draw": draw, "faces": 10, "unit": "deg"}
        rows += [{"metric": "angular_error", "value": error, **common},
                 {"metric": "angular_error_noisy", "value": 20.0 + len(mesh), **common},
                 {"metric": "noise_reading", "value": readings[mesh], **common}]
    return rows + [{"metric": "bar_fresh_vs_best_baseline", "value": 99.0, "source": "x", "mesh": "all", "level": "n1"}]


CASES = [("fresh", "a", "n1", 0), ("fresh", "b", "n1", 0), ("real", "c", "n2", "file")]
READINGS = {"a": 0.4, "b": 1.3, "c": 0.9}


def test_test_cases_are_routed_whole_by_their_reading():
    low = _case_rows(dict(zip(CASES, (1.0, 2.0, 3.0))), READINGS)
    high = _case_rows(dict(zip(CASES, (10.0, 20.0, 30.0))), READINGS)
    routed = bench_routing.route_cases(low, high, 1.0)
    errors = {(r["mesh"], r["routed"]): r["value"] for r in routed if r["metric"] == "angular_error"}
    assert errors == {("a", "low"): 1.0, ("b", "high"): 20.0, ("c", "low"): 3.0}
    assert not any(r["metric"].startswith("bar_") for r in routed)  # the files' own bars are not carried over
    assert len(routed) == 9  # each case keeps every row of the file it went to
    # A file with no readings (scored before they were recorded) is routed by the other's.
    unread = [r for r in high if r["metric"] != "noise_reading"]
    again = bench_routing.route_cases(low, unread, 1.0)
    assert {(r["mesh"], r["routed"]): r["value"] for r in again if r["metric"] == "angular_error"} == errors


def test_test_files_with_other_cases_or_draws_or_no_readings_are_refused():
    low = _case_rows(dict(zip(CASES, (1.0, 2.0, 3.0))), READINGS)
    with pytest.raises(ValueError, match="different cases"):
        bench_routing.route_cases(low, _case_rows(dict(zip(CASES[:2], (1.0, 2.0))), READINGS), 1.0)
    other_draw = [{**r, "value": 21.5} if r["metric"] == "angular_error_noisy" and r["mesh"] == "b" else r for r in low]
    with pytest.raises(ValueError, match="not the same draw"):
        bench_routing.route_cases(low, other_draw, 1.0)
    unread = [r for r in low if r["metric"] != "noise_reading"]
    with pytest.raises(ValueError, match="no noise_reading row"):
        bench_routing.route_cases(unread, unread, 1.0)


@pytest.mark.parametrize("argv, says", [
    (["--quality", "no_such_file_a", "no_such_file_b"], "no results file"),
    (["--levels", "no_such_file"], "needs --low and --high"),
    (["--quality", "a", "b", "--low", "m.msgpack"], "--low and --high name models"),
    (["--quality", "a", "b", "--after-update"], "--after-update routes a --levels file"),
    (["--levels", "no_such_file", "--low", "a.msgpack", "--high", "b.msgpack"], "no results file"),
])
def test_usage_errors_are_refused_before_any_work(argv, says, capsys):
    with pytest.raises(SystemExit) as stop:
        bench_routing.main(argv)
    assert stop.value.code == 2 and says in capsys.readouterr().err


def test_files_that_cannot_be_routed_are_a_usage_error(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(bench_routing, "RESULTS", tmp_path)
    (tmp_path / "levels.json").write_text(json.dumps({"rows": _rows()}))
    with pytest.raises(SystemExit) as stop:
        bench_routing.main(["--levels", "levels", "--low", "a/model.msgpack", "--high", "c/model.msgpack"])
    assert stop.value.code == 2 and "no row of c/model.msgpack" in capsys.readouterr().err


def test_several_levels_files_merge_where_they_agree_and_are_refused_where_they_do_not():
    rows = _rows()
    chain = [{**r, "model": f"{HIGH[0]} -> c/model.msgpack"} for r in rows if r["model"] == HIGH[0]]
    merged = bench_routing.merged_rows({"one": rows, "two": rows[:3] + chain})
    assert len(merged) == len(rows) + len(chain)  # the three shared rows once
    draws = bench_routing.draws_of(merged, LOW, (f"{HIGH[0]} -> c/model.msgpack", 1))
    assert draws["k", "n3"] == (8.0, 4.0, 0.9)
    moved = [{**rows[0], "value": rows[0]["value"] + 0.01}]
    with pytest.raises(ValueError, match="in one and .* in two: not the same draws"):
        bench_routing.merged_rows({"one": rows, "two": moved})


def test_a_cascade_label_names_its_model_and_its_first_stage():
    assert bench_routing.stages_of("a/m.msgpack -> b/m.msgpack") == ("b/m.msgpack", "a/m.msgpack")
    assert bench_routing.stages_of("a/m.msgpack") == ("a/m.msgpack", None)


def test_three_test_files_split_the_cases_between_two_cuts(monkeypatch):
    monkeypatch.setattr(bench_routing, "bars", lambda routed, names: [])  # the bars need the baselines' file
    files = [_case_rows(dict(zip(CASES, (k + 1.0, k + 2.0, k + 3.0))), READINGS) for k in (0.0, 10.0, 20.0)]
    routed = bench_routing.route_cases_between(files, [0.5, 1.0])
    # a reads 0.4 (first file), c 0.9 (middle), b 1.3 (last); a reading at a cut goes above it.
    errors = {(r["mesh"], r["routed"]): r["value"] for r in routed if r["metric"] == "angular_error"}
    assert errors == {("a", 0): 1.0, ("c", 1): 13.0, ("b", 2): 22.0}
    at_cut = bench_routing.route_cases_between(files, [0.4, 1.3])
    assert {r["mesh"]: r["routed"] for r in at_cut if r["metric"] == "angular_error"} == {"a": 1, "c": 1, "b": 2}
    rows = bench_routing.quality_rows_between(files, [0.5, 1.0])
    assert {r["mesh"]: r["routed_to"] for r in rows if r["metric"] == "angular_error"} == \
        {"a": [1, 0, 0], "b": [0, 0, 1], "c": [0, 1, 0]}
    assert all(r["threshold"] == "0.5/1" for r in rows)
    # Two files through the general path give what the two-file routing gives.
    assert bench_routing.route_cases(files[0], files[2], 1.0) == [
        {**r, "routed": ("low", "high")[r["routed"]]} for r in bench_routing.route_cases_between(files[::2], [1.0])]
    with pytest.raises(ValueError, match="3 files need 2 ascending readings"):
        bench_routing.route_cases_between(files, [1.0, 0.5])


@pytest.mark.parametrize("argv, says", [
    (["--quality", "a", "b", "c"], "3 --quality files need --cuts with 2 ascending readings"),
    (["--quality", "a", "b", "c", "--cuts", "1,0.5"], "need --cuts with 2 ascending"),
    (["--quality", "a", "b", "--cuts", "0.5"], "--cuts routes three or more"),
    (["--quality", "a"], "--quality routes two or more files"),
    (["--quality", "a", "b", "c", "--cuts", "0.5,1", "--thresholds", "0.7"], "--thresholds is for two"),
])
def test_cuts_must_fit_the_files(argv, says, capsys):
    with pytest.raises(SystemExit) as stop:
        bench_routing.main(argv)
    assert stop.value.code == 2 and says in capsys.readouterr().err
