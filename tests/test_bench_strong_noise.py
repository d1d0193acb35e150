"""bench_strong_noise's bar: per-mesh means over draws, then the mean over meshes against tuned
bilateral filtering's, met only strictly below it."""

import numpy as np
import pytest

from benchmarks import bench_strong_noise


def _rows(values):
    return [{"metric": "angular_error", "value": v, "method": method, "mesh": mesh, "draw": d}
            for (method, mesh), draws in values.items() for d, v in enumerate(draws)]


def test_the_bar_averages_draws_per_mesh_then_meshes_and_is_met_only_below_bilateral():
    rows = _rows({("bilateral", "a"): [4.0, 6.0], ("bilateral", "b"): [7.0],
                  ("denoise", "a"): [4.0], ("denoise", "b"): [8.0],
                  ("denoise_without_refinement", "a"): [3.0, 5.0], ("denoise_without_refinement", "b"): [6.0],
                  ("noisy", "a"): [30.0], ("noisy", "b"): [30.0]})
    out = bench_strong_noise.bar_rows(rows, 0.5)
    means = {(r["method"], r["mesh"]): r["value"] for r in out if r["metric"] == "mean_angular_error"}
    assert means[("bilateral", "a")] == 5.0 and means[("denoise_without_refinement", "a")] == 4.0
    bars = {r["method"]: r for r in out if r["metric"] == "bar_strong_noise_vs_bilateral"}
    assert set(bars) == {"denoise", "denoise_without_refinement"}
    # denoise: (4 + 8) / 2 = 6 against bilateral's (5 + 7) / 2 = 6: level, so not met.
    assert bars["denoise"]["value"] == bars["denoise"]["bar"] == 6.0 and not bars["denoise"]["met"]
    assert bars["denoise"]["meshes_below_bilateral"] == ["a"]
    assert bars["denoise_without_refinement"]["value"] == 5.0 and bars["denoise_without_refinement"]["met"]
    assert bars["denoise_without_refinement"]["ratio"] == pytest.approx(5.0 / 6.0)


def test_without_bilateral_rows_there_is_no_bar_and_bad_arguments_are_refused(capsys):
    out = bench_strong_noise.bar_rows(_rows({("denoise", "a"): [4.0]}), 0.5)
    assert [r["metric"] for r in out] == ["mean_angular_error"]
    for argv, words in ((["--strength", "0"], "--strength must lie in"), (["--draws", "0"], "--draws must be")):
        with pytest.raises(SystemExit):
            bench_strong_noise.main(argv)
        assert words in capsys.readouterr().err


def test_a_cascade_behind_a_first_stage_that_keeps_the_mesh_is_denoise_with_the_second_network():
    import jax
    import trimesh

    from jaxdenoise import noise, pipeline, unet
    from tests.helpers import TINY, identity_head

    framed = TINY.replace(frame="principal_axes", head_sees_normal=True)
    ico = trimesh.creation.icosphere(3)
    noisy = trimesh.Trimesh(ico.vertices + noise.displacements(ico.vertices, ico.faces, 0.3, rng=0), ico.faces,
                            process=False)
    keep = (identity_head(unet.init_params(jax.random.key(0), framed), framed), framed)  # returns its input normals
    second = (unet.init_params(jax.random.key(3), framed), framed)
    options = pipeline.DenoiseOptions()
    out = bench_strong_noise.cascade_denoise(noisy, keep, *second, options, bench_strong_noise.refinement.ADAPTIVE)
    expected = pipeline.denoise(noisy, *second, options)
    scale = np.ptp(noisy.vertices, axis=0).max()
    np.testing.assert_allclose(out.vertices, expected.vertices, atol=1e-4 * scale)
    np.testing.assert_array_equal(out.faces, noisy.faces)
    assert np.abs(out.vertices - noisy.vertices).max() > 1e-3 * scale  # the second network does move them
