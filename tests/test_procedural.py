"""Procedural test shapes (``jaxdenoise.procedural``): closed, outward, irregular, about the size
asked for, and reproducible from their seed."""

import numpy as np
import pytest

from jaxdenoise.mesh import prepare
from jaxdenoise.procedural import CATEGORIES, procedural_dataset, procedural_mesh


@pytest.mark.parametrize("category", CATEGORIES)
def test_procedural_shapes(category):
    # Every CAD solid (box, prism, frustum, L-block: seed % 4) and two of each smooth family.
    for seed in range(4 if category == "cad" else 2):
        name, mesh = procedural_mesh(category, 3000, seed=seed)
        assert name.startswith(category)
        assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0, name
        assert 2500 < len(mesh.faces) < 3500, name
        prepare(mesh)  # no degenerate faces
        edges = mesh.edges_unique_length
        assert edges.std() / edges.mean() > 0.1, "triangulation should be irregular"


def test_cad_shapes_have_sharp_edges_and_smooth_ones_do_not():
    def largest_dihedral(mesh):
        return float(np.degrees(mesh.face_adjacency_angles.max()))

    assert largest_dihedral(procedural_mesh("cad", 2000, seed=0)[1]) > 80  # a box's right angles
    assert largest_dihedral(procedural_mesh("smooth", 2000, seed=1)[1]) < 40


def test_shapes_repeat_with_their_seed_and_centre_near_the_origin():
    a = procedural_mesh("cad", 1500, seed=3)[1]
    np.testing.assert_array_equal(a.vertices, procedural_mesh("cad", 1500, seed=3)[1].vertices)
    assert not np.array_equal(procedural_mesh("detailed", 1500, seed=0)[1].vertices,
                              procedural_mesh("detailed", 1500, seed=1)[1].vertices)
    np.testing.assert_allclose(0.5 * (a.vertices.min(axis=0) + a.vertices.max(axis=0)), 0.0, atol=1e-12)
    with pytest.raises(ValueError, match="unknown category 'organic'"):
        procedural_mesh("organic")


def test_the_dataset_cycles_through_the_categories_within_its_sizes():
    meshes = procedural_dataset(4, seed=1, min_faces=1000, max_faces=2000)
    assert [n.split("_")[0] for n, _ in meshes] == ["cad", "smooth", "detailed", "cad"]
    assert all(900 < len(m.faces) < 2200 for _, m in meshes)
    np.testing.assert_array_equal(meshes[0][1].vertices, procedural_dataset(4, seed=1, min_faces=1000,
                                                                            max_faces=2000)[0][1].vertices)
