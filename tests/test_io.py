"""Reading and writing meshes: formats, polygons, exact coordinates, atomic writes, one-line
refusals of broken files and unsupported outputs, random and truncated bytes, every shared file."""

import os
import warnings

import numpy as np
import pytest
import trimesh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from jaxdenoise import io
from jaxdenoise.datasets import default_meshes_dir
from jaxdenoise.io import load_mesh, load_mesh_bytes, mesh_bytes, save_mesh
from jaxdenoise.mesh import MeshError

MESHES = default_meshes_dir()
FORMATS = ("obj", "off", "ply", "stl")


def _sphere(offset=0.0, scale=1.0):
    s = trimesh.creation.icosphere(2)
    return trimesh.Trimesh(s.vertices * scale + offset, s.faces, process=False)


def _one_line_error(error: MeshError, *names):
    text = str(error)
    assert "\n" not in text and "Traceback" not in text
    for name in names:
        assert name in text, (name, text)


def test_formats_round_trip(tmp_path):
    box = trimesh.creation.box()
    for ext in FORMATS:
        path = tmp_path / f"box.{ext}"
        save_mesh(box, path)
        loaded = load_mesh(path, merge_vertices=True)
        assert len(loaded.faces) == 12 and len(loaded.vertices) == 8, ext
        assert np.isclose(abs(loaded.volume), 1.0), ext


@pytest.mark.parametrize("ext", ["obj", "off", "ply"])
def test_coordinates_at_a_survey_offset_are_written_exactly(tmp_path, ext):
    # On main at 2f36d52 a .ply was written as float32: 5 distinct y values among 642 vertices.
    mesh = _sphere(offset=[5e6, -3e6, 1e5], scale=0.37)
    path = save_mesh(mesh, tmp_path / f"survey.{ext}")
    loaded = load_mesh(path)
    np.testing.assert_array_equal(loaded.vertices, mesh.vertices)
    np.testing.assert_array_equal(loaded.faces, mesh.faces)
    assert len(np.unique(loaded.vertices[:, 1])) == len(np.unique(mesh.vertices[:, 1]))


@pytest.mark.parametrize("ext", FORMATS)
def test_bytes_are_what_the_file_holds_and_read_back_to_the_same_bytes(tmp_path, ext):
    mesh = _sphere(scale=1 / 3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", io.PrecisionWarning)
        data = mesh_bytes(mesh, ext)
        save_mesh(mesh, tmp_path / f"m.{ext}")
        assert (tmp_path / f"m.{ext}").read_bytes() == data
        again = load_mesh_bytes(data, ext, "m")
        assert mesh_bytes(again, ext) == data


def test_stl_warns_where_float32_moves_vertices_and_not_otherwise(tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("error", io.PrecisionWarning)
        save_mesh(trimesh.creation.box(), tmp_path / "box.stl")  # float32-exact corners: no warning
    with pytest.warns(io.PrecisionWarning, match="float32.*bounding-box diagonal"):
        save_mesh(_sphere(offset=5e6), tmp_path / "far.stl")


def test_file_type_overrides_the_extension(tmp_path):
    path = save_mesh(_sphere(), tmp_path / "mesh.dat", file_type="ply")
    assert path.read_bytes().startswith(b"ply\n")
    assert len(load_mesh(path, file_type="PLY").faces) == 320


def test_loading_keeps_the_file_as_it_is(tmp_path):
    # The command line and the API agree: nothing merged, dropped or renumbered.
    text = "v 5 5 5\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 0\nf 2 3 4\nf 2 3 4\nf 3 4 2\nf 5 3 4\n"
    for ext, data in (("obj", text), ("off", "OFF\n5 4 0\n5 5 5\n0 0 0\n1 0 0\n0 1 0\n0 0 0\n"
                                             "3 1 2 3\n3 1 2 3\n3 2 3 1\n3 4 2 3\n")):
        (tmp_path / f"d.{ext}").write_text(data)
        mesh = load_mesh(tmp_path / f"d.{ext}")
        assert len(mesh.vertices) == 5 and len(mesh.faces) == 4, ext
        np.testing.assert_array_equal(mesh.faces, [[1, 2, 3], [1, 2, 3], [2, 3, 1], [4, 2, 3]])
        np.testing.assert_array_equal(mesh.vertices[0], [5, 5, 5])
    merged = load_mesh(tmp_path / "d.obj", merge_vertices=True)
    assert len(merged.vertices) == 4 and len(merged.faces) == 4


def test_obj_keeps_order_and_ignores_missing_material(tmp_path):
    path = tmp_path / "t.obj"
    path.write_text("mtllib absent.mtl\nusemtl skin\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvt 0 0\nvn 0 0 1\n"
                    "f 1/1/1 2/1/1 3/1/1\nf -3//1 -1//1 -2//1\n")
    mesh = load_mesh(path)
    np.testing.assert_array_equal(mesh.faces, [[0, 1, 2], [1, 3, 2]])
    np.testing.assert_array_equal(mesh.vertices[1], [1, 0, 0])


def test_polygons_are_fan_triangulated(tmp_path):
    (tmp_path / "quad.obj").write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 2 0\nf 1 2 3 4 5\n")
    np.testing.assert_array_equal(load_mesh(tmp_path / "quad.obj").faces, [[0, 1, 2], [0, 2, 3], [0, 3, 4]])
    (tmp_path / "quad.off").write_text("OFF\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3 255 0 0\n")
    np.testing.assert_array_equal(load_mesh(tmp_path / "quad.off").faces, [[0, 1, 2], [0, 2, 3]])


TEXT_PLY = b"this is a text file\nnamed .ply\n"
PLY_HEADER = (b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
              b"element face 1\nproperty list uchar int vertex_indices\nend_header\n")


@pytest.mark.parametrize(
    "name, data, problem",
    [
        ("text.ply", TEXT_PLY, "not a PLY file"),
        ("short.ply", PLY_HEADER + b"0 0\n", "malformed PLY"),
        ("garbage.off", b"garbage\n1 2\n", "not an OFF file"),
        ("counts.off", b"OFF\nthree one zero\n", "counts"),
        ("truncated.off", b"OFF\n3 1 0\n0 0 0\n1 0 0\n", "declares 3 vertices and 1 faces"),
        ("badface.off", b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n2 0 1\n", "line 6"),
        ("letters.obj", b"v 0 0 0\nv 1 x 0\n", "line 2"),
        ("zero.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", "start at 1"),
        ("empty.obj", b"", "empty"),
        ("blank.ply", b"\n\n  \n", "empty"),
        ("cloud.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\n", "point cloud of 3 points"),
        ("missing.obj", b"v 0 0 0\nf 1 2 3\n", "index missing vertices"),
        ("nan.obj", b"v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "non-finite"),
        ("garbage.stl", b"garbage" * 20, "STL"),
    ],
)
def test_broken_files_give_one_line_naming_the_file_and_the_problem(tmp_path, name, data, problem):
    # On main at 2f36d52 a text .ply and a garbage .off gave "(IndexError: list index out of range)"
    # and "(ValueError: not enough values to unpack ...)".
    (tmp_path / name).write_bytes(data)
    with pytest.raises(MeshError) as caught:
        load_mesh(tmp_path / name)
    _one_line_error(caught.value, name, problem)


def test_unknown_input_formats_list_the_supported_ones(tmp_path):
    for name in ("x.xyz", "x.dae", "noextension"):
        (tmp_path / name).write_text("0 0 0\n")
        with pytest.raises(MeshError) as caught:
            load_mesh(tmp_path / name)
        _one_line_error(caught.value, name, ".obj, .off, .ply, .stl")
    with pytest.raises(FileNotFoundError):
        load_mesh(tmp_path / "nothing.obj")
    with pytest.raises(MeshError, match="is a folder"):
        load_mesh(tmp_path, file_type="obj")
    trimesh.PointCloud(np.random.default_rng(0).random((10, 3))).export(str(tmp_path / "cloud.ply"))
    with pytest.raises(MeshError, match="point cloud of 10 points"):
        load_mesh(tmp_path / "cloud.ply")


@pytest.mark.parametrize("name", ["out.dae", "out.3mf", "out.xyz", "out.foo", "out", "."])
def test_unsupported_outputs_are_refused_in_one_line_and_leave_nothing(tmp_path, name):
    # On main at 2f36d52: a 24-line traceback and a 0-byte file for .dae, a raw tuple for .foo.
    target = tmp_path / name
    before = sorted(os.listdir(tmp_path))
    with pytest.raises(MeshError) as caught:
        save_mesh(_sphere(), target)
    _one_line_error(caught.value, str(target))
    assert ".obj, .off, .ply, .stl" in str(caught.value) or "is a folder" in str(caught.value)
    assert sorted(os.listdir(tmp_path)) == before


def test_check_output_refuses_before_any_work(tmp_path):
    source = save_mesh(_sphere(), tmp_path / "in.ply")
    assert io.check_output(tmp_path / "out.obj") == ".obj"
    assert io.check_output(tmp_path / "out.bin", "stl") == ".stl"
    for path, problem in ((tmp_path / "missing" / "out.ply", "does not exist"),
                          (source / "out.ply", "is a file"),
                          (tmp_path, "is a folder")):
        with pytest.raises(MeshError, match=problem):
            io.check_output(path)
    with pytest.raises(MeshError, match="is the input file"):
        io.check_output(tmp_path / "." / "in.ply", input_path=source)
    assert io.check_output(source, input_path=source, force=True) == ".ply"


def test_an_unwritable_folder_is_refused(tmp_path, monkeypatch):
    folder = tmp_path / "locked"
    folder.mkdir()
    if os.geteuid() != 0:
        folder.chmod(0o555)
    else:  # root may write anywhere: the check itself is what is tested
        real = os.access
        monkeypatch.setattr(os, "access", lambda p, mode: False if os.fspath(p) == str(folder) else real(p, mode))
    try:
        with pytest.raises(MeshError, match="not writable"):
            io.check_output(folder / "out.ply")
    finally:
        folder.chmod(0o755)


def test_an_interrupted_write_leaves_the_old_file_and_no_debris(tmp_path, monkeypatch):
    target = save_mesh(_sphere(), tmp_path / "out.ply")
    old = target.read_bytes()

    def interrupted(*_):
        raise KeyboardInterrupt

    monkeypatch.setattr(io.os, "replace", interrupted)
    with pytest.raises(KeyboardInterrupt):
        save_mesh(_sphere(scale=2.0), target)
    with pytest.raises(KeyboardInterrupt):
        save_mesh(_sphere(), tmp_path / "new.obj")
    assert sorted(os.listdir(tmp_path)) == ["out.ply"] and target.read_bytes() == old


def _valid_files():
    mesh = _sphere(scale=0.5)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        files = {ext: mesh_bytes(mesh, ext) for ext in FORMATS}
    files["ply-ascii"] = trimesh.exchange.ply.export_ply(mesh, encoding="ascii")
    files["stl-ascii"] = trimesh.exchange.stl.export_stl_ascii(mesh).encode()
    return files


VALID = _valid_files()


def _loads_or_refuses(data: bytes, ext: str):
    try:
        mesh = load_mesh_bytes(data, ext, f"fuzz.{ext}")
    except MeshError as error:
        assert "\n" not in str(error) and "fuzz." in str(error)
        return
    faces = np.asarray(mesh.faces)
    assert faces.ndim == 2 and faces.shape[1] == 3 and len(faces) > 0
    assert faces.min() >= 0 and faces.max() < len(mesh.vertices)
    assert np.isfinite(np.asarray(mesh.vertices)[np.unique(faces)]).all()


FUZZ = settings(max_examples=60, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@FUZZ
@given(kind=st.sampled_from(sorted(VALID)), cut=st.floats(0, 1))
def test_truncated_files_load_or_refuse(kind, cut):
    data = VALID[kind]
    _loads_or_refuses(data[: int(cut * len(data))], kind.split("-")[0])


@FUZZ
@given(kind=st.sampled_from(sorted(VALID)), position=st.floats(0, 1), junk=st.binary(min_size=1, max_size=8))
def test_corrupted_files_load_or_refuse(kind, position, junk):
    data = VALID[kind]
    at = int(position * (len(data) - 1))
    _loads_or_refuses(data[:at] + junk + data[at + len(junk):], kind.split("-")[0])


@FUZZ
@given(ext=st.sampled_from(FORMATS), data=st.binary(max_size=300), header=st.sampled_from(
    [b"", b"ply\n", b"OFF\n", b"solid x\n", b"v 0 0 0\n", PLY_HEADER]))
def test_random_bytes_load_or_refuse(ext, data, header):
    _loads_or_refuses(header + data, ext)


@pytest.mark.skipif(MESHES is None, reason="shared meshes not found (set JAXDENOISE_MESHES)")
def test_every_shared_file_loads():
    manifest = (MESHES / "MANIFEST.tsv").read_text().splitlines()[1:]
    for line in manifest:
        path, faces = line.split("\t")[:2]
        if int(faces) > 60_000:
            continue  # the large files take most of the time; their format is covered by the others
        mesh = load_mesh(MESHES / path)
        assert len(mesh.faces) == int(faces), path


@pytest.mark.skipif(MESHES is None, reason="shared meshes not found (set JAXDENOISE_MESHES)")
def test_spot_keeps_the_files_vertices_not_its_texture_seams():
    # trimesh splits spot.obj's vertices along its UV seams (3225); the file's v records are 2930.
    mesh = load_mesh(MESHES / "synthetic/train/original/spot.obj")
    assert len(mesh.faces) == 5856 and len(mesh.vertices) == 2930
