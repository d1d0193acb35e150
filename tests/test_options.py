"""DenoiseOptions: defaults, refusals, and no JAX needed to read them."""

import subprocess
import sys

import pytest

from jaxdenoise import options


def test_defaults_are_denoise_s_and_the_paper_s_constants():
    o = options.DenoiseOptions()
    assert o.iterations == options.DENOISE_ITERATIONS
    assert o.multiscale_iterations == options.PAPER_MULTISCALE_ITERATIONS == (80, 20, 20)
    assert options.PAPER_ITERATIONS == 60
    assert o.refinement in options.REFINEMENTS and o.frame_averaging in options.FRAME_AVERAGING


@pytest.mark.parametrize("field, value, message", [
    ("refinement", "median", "refinement must be one of"),
    ("frame_averaging", "random", "frame_averaging must be one of"),
    ("iterations", -1, "iterations must be a whole number >= 0, got -1"),
    ("patch_faces", 0, "patch_faces must be a whole number >= 1, got 0"),
    ("halo_rings", 1.5, "halo_rings must be a whole number >= 0, got 1.5"),
])
def test_unknown_choices_are_refused_with_the_known_ones(field, value, message):
    with pytest.raises(ValueError, match=message):
        options.DenoiseOptions(**{field: value})


def test_reading_the_options_imports_no_jax():
    code = ("import sys, jaxdenoise.options as o; o.DenoiseOptions(); "
            "assert 'jax' not in sys.modules, sorted(m for m in sys.modules if m.startswith('jax'))")
    subprocess.run([sys.executable, "-c", code], check=True)
