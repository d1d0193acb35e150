"""Each baseline returns a new mesh, leaves its input alone and lowers the error of a noisy sphere."""

import numpy as np
import pytest
import trimesh

from jaxdenoise import baselines as jb
from jaxdenoise.metrics import mean_angular_error
from jaxdenoise.noise import add_noise


@pytest.fixture(scope="module")
def pair():
    clean = trimesh.creation.icosphere(subdivisions=4)
    return add_noise(clean, "n2", seed=0), clean


@pytest.mark.parametrize("name", list(jb.BASELINES))
def test_baseline_denoises_a_sphere(name, pair):
    baseline = jb.get(name)
    if not baseline.available():
        pytest.skip(baseline.missing)
    noisy, clean = pair
    before = noisy.vertices.copy()
    result = baseline(noisy)
    assert result is not noisy and isinstance(result, trimesh.Trimesh)
    np.testing.assert_array_equal(noisy.vertices, before)
    np.testing.assert_array_equal(result.faces, noisy.faces)
    assert mean_angular_error(result, clean) < 0.7 * mean_angular_error(noisy, clean)


def test_interface():
    assert set(jb.available()) >= {"bilateral", "laplacian", "taubin", "hc"}
    for baseline in jb.BASELINES.values():
        assert set(baseline.grid) <= set(baseline.defaults) and baseline.description
        assert all(list(v) == sorted(v) and len(set(v)) == len(v) for v in baseline.grid.values())
    with pytest.raises(TypeError):
        jb.get("laplacian")(trimesh.creation.icosphere(1), nonsense=1)
    with pytest.raises(KeyError):
        jb.get("nonsense")


def test_unavailable_is_explained():
    ghost = jb.Baseline("ghost", lambda v, f: v, {}, {}, "needs a module", requires=("module", "no_such_module_xyz"))
    assert not ghost.available() and "no_such_module_xyz" in ghost.missing
    with pytest.raises(jb.BaselineUnavailable):
        ghost(trimesh.creation.icosphere(1))


# A scan's fringe as it came out of a simulated scan of sharp_sphere: two faces on an edge, and a
# third face touching them at one vertex (every edge but one on the border).
FRINGE_FACES = np.array([[0, 1, 2], [0, 2, 3], [1, 4, 5]])


def test_umbrella_operator_averages_each_vertex_one_ring_on_an_open_mesh():
    patch = trimesh.creation.icosphere(subdivisions=2)
    patch = trimesh.Trimesh(patch.vertices, patch.faces[patch.vertices[patch.faces][:, :, 2].min(1) > -0.2],
                            process=False)  # an open cap: its border vertices are on border edges
    faces = np.vstack([patch.faces, [[len(patch.vertices), len(patch.vertices), len(patch.vertices)]]])
    operator = jb.umbrella_operator(len(patch.vertices) + 2, faces).toarray()
    neighbours = patch.vertex_neighbors
    for vertex, ring in enumerate(neighbours):
        if not ring:
            continue  # a vertex of the icosphere left on no face
        expected = np.zeros(len(operator))
        expected[ring] = 1.0 / len(ring)
        np.testing.assert_allclose(operator[vertex], expected)
    # a vertex whose only face is degenerate, and one on no face, stay where they are
    assert operator[len(patch.vertices), len(patch.vertices)] == 1.0
    assert operator[-1, -1] == 1.0 and operator[-1].sum() == 1.0
    assert np.all(np.isreal(np.linalg.eigvals(operator)))


def test_umbrella_operator_is_trimesh_operator_on_a_closed_mesh():
    # closed meshes see every edge from both ends already: their smoothing results are unchanged
    sphere = trimesh.creation.icosphere(subdivisions=2)
    ours = jb.umbrella_operator(len(sphere.vertices), sphere.faces).toarray()
    theirs = trimesh.smoothing.laplacian_calculation(sphere).toarray()
    np.testing.assert_allclose(ours, theirs)


@pytest.mark.parametrize("name", ["laplacian", "taubin", "hc"])
def test_trimesh_filters_stay_bounded_on_a_scan_fringe(name):
    vertices = np.random.default_rng(0).normal(size=(6, 3))
    settings = {"hc": dict(alpha=0.05, beta=0.5, iterations=160),  # as tuned on scans
                "taubin": dict(lamb=0.5, nu=0.53, iterations=160),
                "laplacian": dict(lamb=0.5, iterations=160)}[name]
    result = jb.get(name)((vertices, FRINGE_FACES), **settings)
    diagonal = np.linalg.norm(vertices.max(0) - vertices.min(0))
    assert np.all(np.isfinite(result.vertices))
    assert np.linalg.norm(result.vertices - vertices, axis=1).max() < diagonal


def test_tune_picks_the_best_grid_point(pair):
    result = jb.tune("laplacian", [pair], "n2", grid={"iterations": [0, 3]})
    assert result.params["iterations"] == 3 and len(result.trials) == 2
    assert result.score == min(t["angular_error"] for t in result.trials)


def test_coordinate_search_matches_full_grid_and_flags_edges(pair):
    grid = {"lamb": [0.2, 0.5, 0.9], "iterations": [1, 3, 6]}
    coordinate = jb.tune("laplacian", [pair], "n2", grid=grid, search="coordinate")
    full = jb.tune("laplacian", [pair], "n2", grid=grid, search="full")
    assert len(full.trials) == 9 and full.rounds == 0
    assert coordinate.score <= full.score + 1e-9 and len(coordinate.trials) <= 9
    scored = {(t["params"]["lamb"], t["params"]["iterations"]) for t in coordinate.trials}
    best = coordinate.params
    # At convergence every value of each axis was tried through the final point.
    assert {(v, best["iterations"]) for v in grid["lamb"]} <= scored
    assert {(best["lamb"], v) for v in grid["iterations"]} <= scored
    for key, values in grid.items():
        on_edge = best[key] in (values[0], values[-1])
        assert (key in coordinate.edges) == on_edge
        if on_edge:
            assert coordinate.edges[key] == ("low" if best[key] == values[0] else "high")
            assert coordinate.edge_gaps[key] >= 0


def test_sd_options_are_the_names_meshdenoiser_reads():
    text = jb.sd_options(**jb.SD_DEFAULTS)
    names = [line.split(" ", 1)[0] for line in text.splitlines() if line and not line.startswith("#")]
    assert names == ["Lambda", "Eta", "Mu", "Nu", "MaxFilterIterations", "MeshUpdateClosenessWeight",
                     "MeshUpdateIterations", "OuterIterations"]
    assert "\t" not in text
