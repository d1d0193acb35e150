"""bench_clean's measures and inputs: a mesh against itself and against a shifted copy, the
primitives it scores, and its summary rows."""

import numpy as np
import pytest
import trimesh

from benchmarks import bench_clean


def test_a_mesh_against_itself_is_unharmed_and_a_shift_is_measured_exactly():
    box = trimesh.creation.box()
    assert bench_clean.harm(box.copy(), box) == {"max_displacement": 0.0, "hausdorff_distance": 0.0,
                                                 "angular_error": 0.0}
    shifted = trimesh.Trimesh(box.vertices + [0.0, 0.0, 0.1], box.faces, process=False)
    measured = bench_clean.harm(shifted, box)
    diagonal = np.sqrt(3.0)
    assert measured["max_displacement"] == pytest.approx(0.1 / diagonal)
    # The top and bottom vertices of the shifted box lie 0.1 off the input's surface; the side
    # ones stay on it.
    assert measured["hausdorff_distance"] == pytest.approx(0.1 / diagonal)
    assert measured["angular_error"] == pytest.approx(0.0, abs=1e-9)


def test_every_primitive_is_a_closed_outward_mesh():
    shapes = bench_clean.primitives()
    assert {"box", "cylinder_8", "cone_64", "icosphere_0", "icosphere_3", "torus", "extruded_L"} <= set(shapes)
    for name, shape in shapes.items():
        assert shape.is_watertight and shape.volume > 0, name


def test_the_summary_counts_the_meshes_that_meet_every_target():
    rows = []
    for mesh, values in {"a": (0.001, 0.001, 0.5), "b": (0.01, 0.001, 0.5)}.items():
        for method in bench_clean.METHODS:
            for metric, value in zip(bench_clean.TARGETS, values):
                row = {"metric": metric, "value": value, "mesh": mesh, "faces": 12, "method": method,
                       "met": value <= bench_clean.TARGETS[metric]}
                if method == "denoise":
                    row["not_worse_than_bilateral"] = True
                rows.append(row)
    summary = {(r["metric"], r["method"]): r for r in bench_clean.summary(rows)}
    assert summary[("worst_max_displacement", "denoise")]["mesh"] == "b"
    assert summary[("meshes_meeting_max_displacement", "denoise")]["value"] == 1
    every = summary[("meshes_meeting_every_target", "denoise")]
    assert (every["value"], every["of"], every["missed"]) == (1, 2, ["b"])
