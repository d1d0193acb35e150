"""The bundled default's routes (:mod:`jaxdenoise.routing`): the cuts, the networks each route
runs, the refinement each route ends with, and that ``denoise`` without a network of the
caller's runs exactly its route's stages."""

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
import trimesh

from jaxdenoise import denoise, mesh, noise, noise_level, pipeline, refinement, routing, unet, vertex_update

RESULTS = Path(__file__).resolve().parent.parent / "benchmarks" / "results"


@pytest.mark.parametrize("reading, name", [(0.0, "low"), (0.69, "low"), (0.7, "middle"), (1.0, "middle"),
                                           (1.1, "high"), (5.0, "high")])
def test_a_reading_takes_the_route_whose_range_holds_it_and_a_cut_goes_above(reading, name):
    assert routing.route_for(reading).name == name


@pytest.mark.parametrize("reading", [-0.1, math.nan, math.inf])
def test_a_reading_that_is_not_a_noise_level_is_refused(reading):
    with pytest.raises(ValueError, match="noise reading"):
        routing.route_for(reading)


def test_the_routes_cover_every_reading_in_order():
    cuts = [route.below for route in routing.ROUTES]
    assert cuts == sorted(cuts) and cuts[-1] == math.inf


def test_every_route_s_networks_are_shipped_and_single_scale():
    for route in routing.ROUTES:
        networks = routing.stages(route)
        assert len(networks) == len(route.files)
        assert not any(config.multi_scale for _, config in networks)


@pytest.mark.parametrize("name, chosen_in", [("middle", "refinement_train_n2_scans_control"),
                                              ("high", "refinement_train_n3_control_then_cascade")])
def test_a_route_s_refinement_is_the_one_chosen_for_its_output_at_its_level_on_the_training_meshes(name, chosen_in):
    rows = json.loads((RESULTS / f"{chosen_in}.json").read_text())["rows"]
    chosen = next(r for r in rows if r["metric"] == "adaptive_angular_error_mean")
    adaptive = next(route for route in routing.ROUTES if route.name == name).adaptive
    assert (adaptive["flat"], adaptive["general"]) == (chosen["flat"], chosen["general"])
    # A rounded threshold must split the file's cases as the chosen one does.
    shares = np.array([r["value"] for r in rows if r["metric"] == "flat_share"])
    np.testing.assert_array_equal(shares > adaptive["threshold"], shares > chosen["threshold"])


def test_the_low_route_keeps_denoise_s_refinement_which_beat_one_chosen_for_it():
    # On the low route's own n1 cases denoise's rule (not chosen on them) scores below the rule
    # chosen on them, left out a mesh at a time (benchmarks/results/refinement_by_route.json).
    rows = json.loads((RESULTS / "refinement_by_route.json").read_text())["rows"]
    low = {r["metric"]: r["value"] for r in rows if r["file"] == "refinement_train_n1_low" and r["level"] == "n1"
           and r["mesh"] == "train"}
    assert low["product_rule_angular_error_level_mean"] < low["level_rule_angular_error_level_mean_left_out"]
    assert routing.ROUTES[0].adaptive is refinement.ADAPTIVE and routing.ROUTES[0].name == "low"


@pytest.mark.parametrize("level, name", [("n1", "low"), ("n2", "middle"), ("n3", "high")])
def test_the_default_runs_its_route_s_stages_then_its_refinement(level, name):
    # A sphere reads 0.47 / 0.87 / 1.21 at the three levels: one route each.
    noisy = noise.add_noise(trimesh.creation.icosphere(subdivisions=3), level, seed=0)
    prepared = mesh.prepare(noisy).without_repeated_faces()
    sigma = noise_level.noise_sigma(prepared.vertices, prepared.faces)
    route = routing.route_for(noise_level.noise_channel(prepared.vertices, prepared.faces, sigma))
    assert route.name == name and pipeline.route_taken(noisy) == route
    options = pipeline.DenoiseOptions(noise_bound=None)
    seen = prepared
    for k, (params, config) in enumerate(routing.stages(route)):
        normals = pipeline.predict_normals(seen, params, config, options, sigma=sigma if k == 0 else None)
        moved = vertex_update.update_vertices(seen.vertices, prepared.faces, normals, iterations=options.iterations)
        seen = dataclasses.replace(prepared, vertices=np.asarray(moved))
    expected = refinement.refine_adaptive(seen.vertices, prepared.faces, adaptive=route.adaptive)
    got = denoise(noisy, options=options)
    np.testing.assert_allclose(np.asarray(got.vertices), prepared.to_trimesh(expected, np.asarray(noisy.faces)).vertices,
                               atol=1e-9)


def test_a_config_without_params_is_refused_not_ignored():
    # The default's routes bring their own networks, so a config alone would describe nothing run.
    sphere = trimesh.creation.icosphere(subdivisions=2)
    before = sphere.vertices.copy()
    with pytest.raises(ValueError, match="a config but no params"):
        denoise(sphere, config=unet.UNetConfig(widths=(4, 4, 4)))
    np.testing.assert_array_equal(sphere.vertices, before)
