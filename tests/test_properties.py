"""Property-based checks (hypothesis) that every input ends in a result or a MeshError (issue 24).

Random meshes go through :func:`jaxdenoise.denoise` with a tiny untrained network (the
properties hold whatever the weights; a small network keeps compiles short); random and
truncated bytes go through :func:`jaxdenoise.io.load_mesh`. Example counts are fixed and the
examples derandomised, so a CI run is the same every time and stays within its time budget.
"""

import tempfile
import warnings
from functools import cache
from pathlib import Path

import jax
import numpy as np
import pytest
import trimesh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import jaxdenoise
from jaxdenoise import io as jio

TINY = jaxdenoise.UNetConfig(m=4, widths=(8, 16, 16), head_width=32)
OPTIONS = jaxdenoise.DenoiseOptions(iterations=5)



def fixed(examples: int) -> settings:
    """``examples`` derandomised examples, no deadline, no example database on disk."""
    return settings(max_examples=examples, derandomize=True, deadline=None, database=None, print_blob=False,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def _grid(n=7):
    x, y = np.meshgrid(np.arange(n + 1.0), np.arange(n + 1.0), indexing="ij")
    vertices = np.c_[x.ravel(), y.ravel(), np.zeros(x.size)]
    index = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = index[:-1, :-1].ravel(), index[1:, :-1].ravel(), index[1:, 1:].ravel(), index[:-1, 1:].ravel()
    return vertices, np.vstack([np.c_[a, b, c], np.c_[a, c, d]])


_SPHERE = trimesh.creation.icosphere(1)
BASES = {"icosphere": (np.asarray(_SPHERE.vertices), np.asarray(_SPHERE.faces)), "grid": _grid()}


@st.composite
def meshes(draw):
    """A random mesh: a subset of a base mesh's faces, jittered, scaled and offset, with defects."""
    vertices, faces = BASES[draw(st.sampled_from(sorted(BASES)))]
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    # Mostly large enough for the network (MIN_COMPONENT_FACES), sometimes a handful of faces.
    kept = draw(st.integers(1, len(faces)) if draw(st.integers(0, 3)) == 0 else st.integers(70, len(faces)))
    faces = faces[np.sort(rng.permutation(len(faces))[:kept])]
    vertices = vertices + rng.normal(scale=0.02, size=vertices.shape)
    scale = 10.0 ** draw(st.floats(-9, 9))
    # An offset in the mesh's own units or in absolute ones (survey coordinates of a small part).
    unit = scale if draw(st.booleans()) else 1.0
    offset = draw(st.sampled_from([0.0, 1.0, -3e3, 5e6, 1e9])) * unit * np.array([1.0, -0.5, 0.25])
    vertices = vertices * scale + offset
    extra_faces = []
    for _ in range(draw(st.integers(0, 3))):  # duplicated vertices, some corners moved onto them
        source = int(rng.choice(faces.ravel()))
        vertices = np.vstack([vertices, vertices[source]])
        faces = np.where((faces == source) & (rng.random(faces.shape) < 0.5), len(vertices) - 1, faces)
    for _ in range(draw(st.integers(0, 3))):  # unreferenced vertices, anywhere
        vertices = np.vstack([vertices, rng.normal(size=3) * scale * 10])
    for _ in range(draw(st.integers(0, 3))):  # a repeated index
        a, b = rng.choice(faces.ravel(), 2)
        extra_faces.append([a, a, b])
    for _ in range(draw(st.integers(0, 2))):  # zero area: a new vertex on an edge
        a, b = faces[rng.integers(len(faces))][:2]
        vertices = np.vstack([vertices, 0.5 * (vertices[a] + vertices[b])])
        extra_faces.append([a, b, len(vertices) - 1])
    for _ in range(draw(st.integers(0, 3))):  # duplicated faces, either winding
        face = faces[rng.integers(len(faces))]
        extra_faces.append(face if rng.random() < 0.5 else face[::-1])
    if extra_faces:
        faces = np.vstack([faces, np.asarray(extra_faces, dtype=faces.dtype)])
    faces = faces[rng.permutation(len(faces))]
    if draw(st.booleans()) and draw(st.booleans()):  # a quarter of the meshes get a NaN or an inf
        vertices[rng.integers(len(vertices)), rng.integers(3)] = draw(st.sampled_from([np.nan, np.inf, -np.inf]))
    return trimesh.Trimesh(vertices, faces, process=False)


@cache
def _params():
    return jaxdenoise.init_params(jax.random.key(0), TINY)


def _denoise(m):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", jaxdenoise.MeshWarning)
        return jaxdenoise.denoise(m, _params(), TINY, OPTIONS)


@fixed(24)
@given(meshes())
def test_denoise_gives_a_result_or_a_mesh_error(m):
    vertices, faces = np.array(m.vertices), np.array(m.faces)
    used = np.unique(faces)
    try:
        out = _denoise(m)
    except jaxdenoise.MeshError:
        return
    assert np.isfinite(vertices[used]).all(), "non-finite used vertices were not refused"
    np.testing.assert_array_equal(out.faces, faces)
    assert out.vertices.shape == vertices.shape
    assert np.isfinite(out.vertices[used]).all()
    # Vertices no face uses come back bit for bit, unless they sit where a used one does (a copy
    # of a used vertex moves with it, as UV seams do).
    unused = [i for i in np.setdiff1d(np.arange(len(vertices)), used)
              if not (vertices[used] == vertices[i]).all(axis=1).any()]
    np.testing.assert_array_equal(out.vertices[unused], vertices[unused])
    np.testing.assert_array_equal(m.vertices, vertices)  # the input is untouched
    np.testing.assert_array_equal(m.faces, faces)
    np.testing.assert_array_equal(_denoise(m).vertices, out.vertices)  # the same result twice


# What each reader meets: valid files of each format (text and binary) to truncate and corrupt.
def _valid_files() -> dict[str, list[bytes]]:
    sphere = trimesh.creation.icosphere(1)
    out = {}
    for suffix, kinds in ((".obj", [{}]), (".off", [{}]), (".ply", [{"encoding": "ascii"}, {"encoding": "binary"}]),
                          (".stl", [{"file_type": "stl_ascii"}, {"file_type": "stl"}])):
        out[suffix] = []
        for kind in kinds:
            data = sphere.export(file_type=kind.pop("file_type", suffix[1:]), **kind)
            out[suffix].append(data.encode() if isinstance(data, str) else data)
    return out


VALID = _valid_files()


@st.composite
def damaged_bytes(draw, suffix):
    """Random bytes, or a valid file truncated, with a few bytes overwritten."""
    if draw(st.booleans()):
        return draw(st.binary(min_size=1, max_size=400))
    data = bytearray(draw(st.sampled_from(VALID[suffix])))
    data = data[: draw(st.integers(1, len(data)))]
    for _ in range(draw(st.integers(0, 3))):
        data[draw(st.integers(0, len(data) - 1))] = draw(st.integers(0, 255))
    return bytes(data)


@pytest.mark.parametrize("suffix", jio.FORMATS)
def test_load_mesh_gives_a_mesh_or_a_mesh_error(suffix):
    @fixed(40)
    @given(damaged_bytes(suffix))
    def check(data):
        with tempfile.TemporaryDirectory() as folder:
            path = Path(folder) / f"mesh{suffix}"
            path.write_bytes(data)
            try:
                m = jio.load_mesh(path)
            except jaxdenoise.MeshError:
                return
            assert isinstance(m, trimesh.Trimesh) and len(m.faces) > 0
            assert np.isfinite(m.vertices).all()

    check()
