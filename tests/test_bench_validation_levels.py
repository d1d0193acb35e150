"""bench_validation_levels' crease rows: a network that returns its input leaves clean creases
exact, one that filters does not, and the means are over the meshes with crease faces."""

import jax
import numpy as np
import pytest
import trimesh

from benchmarks import bench_validation_levels
from jaxdenoise import unet
from jaxdenoise.training import examples

SMALL = unet.UNetConfig(widths=(8, 8, 8), head_width=16, filter_blend=2, blend_bilateral=1, border_channel=False,
                        in_features=6)


def _meshes():
    box = trimesh.creation.box().subdivide().subdivide()
    sphere = trimesh.creation.icosphere(2)
    return [examples.training_mesh("box", box, category="cad"), examples.training_mesh("sphere", sphere, category="cad")]


def _by(rows, metric, mesh):
    (row,) = [r for r in rows if r["metric"] == metric and r["mesh"] == mesh]
    return row["value"]


def test_a_network_that_returns_its_input_keeps_clean_creases_and_a_filtering_one_blurs_them():
    meshes = _meshes()
    identity = SMALL.replace(head_output="blend")  # starts as the identity (see test_unet)
    rows = bench_validation_levels.crease_rows(unet.init_params(jax.random.key(0), identity), identity, meshes)
    assert _by(rows, "clean_cad_near_creases_deg", "box") == pytest.approx(0.0, abs=0.05)
    assert _by(rows, "clean_cad_away_creases_deg", "box") == pytest.approx(0.0, abs=0.05)
    # The sphere has no face 30 degrees from a neighbour: no crease error, and no say in its mean.
    assert _by(rows, "clean_cad_near_creases_deg", "sphere") is None
    (near_mean,) = [r for r in rows if r["metric"] == "clean_cad_near_creases_deg" and r["mesh"] == "mean"]
    assert near_mean["meshes"] == 1 and near_mean["value"] == pytest.approx(_by(rows, "clean_cad_near_creases_deg", "box"))
    (away_mean,) = [r for r in rows if r["metric"] == "clean_cad_away_creases_deg" and r["mesh"] == "mean"]
    assert away_mean["meshes"] == 2
    # A fresh network with a free output moves the normals, so the same rows measure a blur.
    fresh = bench_validation_levels.crease_rows(unet.init_params(jax.random.key(0), SMALL), SMALL, meshes)
    assert _by(fresh, "clean_cad_near_creases_deg", "box") > 1.0
    box_row = next(r for r in fresh if r["mesh"] == "box" and r["metric"] == "clean_cad_near_creases_deg")
    assert 0 < box_row["crease_faces"] < box_row["faces"]
    assert all(np.isfinite(r["value"]) for r in fresh if r["value"] is not None)


@pytest.mark.parametrize("text", ["0", "-2", "two", "1.5"])
def test_passes_must_be_a_whole_number_of_at_least_one(text, capsys):
    with pytest.raises(SystemExit) as stop:
        bench_validation_levels.main(["--passes", text])
    assert stop.value.code == 2 and "--passes" in capsys.readouterr().err


def test_after_the_update_a_network_that_returns_its_input_leaves_the_draw_as_it_is_and_a_filter_moves_it():
    from jaxdenoise import training

    meshes = _meshes()
    train = training.TrainConfig(levels=("n1", "n3"))
    identity = SMALL.replace(head_output="blend")
    params = unet.init_params(jax.random.key(0), identity)
    raw = bench_validation_levels.score(params, identity, meshes, train)
    once = bench_validation_levels.after_update(params, identity, meshes, train)
    twice = bench_validation_levels.after_update(params, identity, meshes, train, [(params, identity)])
    assert [(r["mesh"], r["level"]) for r in once] == [(r["mesh"], r["level"]) for r in raw]
    # The vertex update towards a mesh's own normals moves nothing: the noisy draw's error, three ways.
    for r, o, t in zip(raw, once, twice):
        assert r["value"] > 1.0  # the draws are noisy
        assert o["value"] == pytest.approx(r["value"], abs=1e-3)
        assert t["value"] == pytest.approx(r["value"], abs=1e-3)
    fresh = unet.init_params(jax.random.key(0), SMALL)
    moved = bench_validation_levels.after_update(fresh, SMALL, meshes, train)
    assert max(abs(m["value"] - r["value"]) for m, r in zip(moved, raw)) > 0.5


def test_plain_neighbours_zeroes_only_the_neighbour_weights_and_gives_the_plain_mean_network():
    weighted = SMALL.replace(neighbour_weights="bilateral", neighbour_start="spread")
    params = unet.init_params(jax.random.key(1), weighted)
    plain = bench_validation_levels.plain_neighbours(params)
    reference = unet.init_params(jax.random.key(1), SMALL.replace(neighbour_weights="bilateral"))
    for name in ("down0", "up0", "fuse0"):
        assert float(np.abs(np.asarray(params[name]["r"])).max()) > 0.0
        assert float(np.abs(np.asarray(plain[name]["r"])).max()) == 0.0
    flat = lambda p: {jax.tree_util.keystr(k): np.asarray(v) for k, v in jax.tree_util.tree_leaves_with_path(p)}  # noqa: E731
    assert flat(plain).keys() == flat(reference).keys()
    assert all(np.array_equal(flat(plain)[k], flat(reference)[k]) for k in flat(reference))
