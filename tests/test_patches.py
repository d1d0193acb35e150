"""Breadth-first patches (paper 6.2): ownership, sizes, halos, components, submeshes."""

import numpy as np
import pytest
import trimesh

from jaxdenoise import patches as pt
from jaxdenoise.facet_graph import facet_graph
from jaxdenoise.mesh import prepare


def _faces(mesh):
    return np.asarray(mesh.faces, dtype=np.int64)


def _several_components():
    parts = [trimesh.creation.icosphere(subdivisions=3)]
    parts += [trimesh.creation.icosphere(subdivisions=1).apply_translation([3.0 * k, 0, 0]) for k in (1, 2)]
    parts.append(trimesh.creation.box().apply_translation([0, 4.0, 0]))
    return trimesh.util.concatenate(parts)


def _check_cover(graph, result, max_faces, halo_rings):
    owners = np.zeros(graph.n_node, dtype=int)
    matrix = pt.adjacency(graph)
    for patch in result:
        assert patch.face_ids.dtype == np.int64 and patch.core_mask.dtype == bool
        assert np.all(np.diff(patch.face_ids) > 0)
        assert patch.face_ids.size <= max_faces
        core = patch.face_ids[patch.core_mask]
        assert core.size >= 1
        np.add.at(owners, core, 1)
        # The halo holds the whole k-ring of the core.
        assert np.isin(pt.rings(matrix, core, halo_rings), patch.face_ids).all()
    np.testing.assert_array_equal(owners, 1)


@pytest.mark.parametrize("max_faces,halo_rings", [(600, 2), (1500, 4), (300, 1)])
def test_every_face_owned_once_and_patches_fit(max_faces, halo_rings):
    graph = facet_graph(_faces(trimesh.creation.icosphere(subdivisions=4)))
    result = pt.make_patches(graph, max_faces, halo_rings)
    assert len(result) > 1
    _check_cover(graph, result, max_faces, halo_rings)


def test_several_components():
    graph = facet_graph(_faces(_several_components()))
    result = pt.make_patches(graph, 400, 2, seed=5)
    _check_cover(graph, result, 400, 2)


def test_plain_dual_graph_rings():
    graph = facet_graph(_faces(trimesh.creation.icosphere(subdivisions=4)), kind="dual")
    _check_cover(graph, pt.make_patches(graph, 800, 3), 800, 3)


def test_one_patch_when_the_mesh_fits():
    graph = facet_graph(_faces(trimesh.creation.icosphere(subdivisions=3)))
    (only,) = pt.make_patches(graph, graph.n_node, 5)
    np.testing.assert_array_equal(only.face_ids, np.arange(graph.n_node))
    assert only.core_mask.all()


def test_halo_larger_than_the_budget_still_covers():
    # One face's 3-ring already holds more than 10 faces: patches then exceed max_faces, but
    # every face is still owned once and every core keeps its halo.
    graph = facet_graph(_faces(trimesh.creation.icosphere(subdivisions=2)))
    result = pt.make_patches(graph, 10, 3)
    owners = np.zeros(graph.n_node, dtype=int)
    for patch in result:
        np.add.at(owners, patch.face_ids[patch.core_mask], 1)
    np.testing.assert_array_equal(owners, 1)


def test_rings_grow_breadth_first():
    graph = facet_graph(_faces(trimesh.creation.icosphere(subdivisions=3)), kind="dual")
    matrix = pt.adjacency(graph)
    np.testing.assert_array_equal(pt.rings(matrix, np.array([0]), 0), [0])
    one = pt.rings(matrix, np.array([0]), 1)
    assert one.size == 4  # a triangle and its three edge neighbours
    two = pt.rings(matrix, np.array([0]), 2)
    assert np.isin(one, two).all() and two.size > one.size


def test_training_patch_is_connected_and_sized():
    graph = facet_graph(_faces(trimesh.creation.icosphere(subdivisions=4)))
    rng = np.random.default_rng(0)
    ids = pt.training_patch(graph, 1000, rng)
    assert ids.size == 1000 and np.unique(ids).size == 1000
    # Connected: breadth-first from any face of the patch, inside it, reaches all of it.
    matrix = pt.adjacency(graph)[ids][:, ids]
    reached = np.zeros(ids.size, dtype=bool)
    reached[0] = True
    for _ in range(ids.size):
        grown = (matrix @ reached.astype(np.int8)) > 0
        if (grown == reached).all():
            break
        reached = grown
    assert reached.all()
    other = pt.training_patch(graph, 1000, np.random.default_rng(1))
    assert not np.array_equal(ids, other)
    np.testing.assert_array_equal(pt.training_patch(graph, 10**6, rng), np.arange(graph.n_node))


def test_training_patch_spans_small_components():
    graph = facet_graph(_faces(_several_components()))
    ids = pt.training_patch(graph, graph.n_node - 3, np.random.default_rng(2))
    assert ids.size == graph.n_node - 3


def test_submesh_reindexes_vertices():
    mesh = trimesh.creation.icosphere(subdivisions=2)
    vertices, faces = np.asarray(mesh.vertices), _faces(mesh)
    face_ids = np.array([7, 3, 100, 42])
    sub_vertices, sub_faces, vertex_ids = pt.submesh(vertices, faces, face_ids)
    np.testing.assert_array_equal(vertex_ids[sub_faces], faces[face_ids])
    np.testing.assert_array_equal(sub_vertices, vertices[vertex_ids])
    assert sub_faces.max() == len(vertex_ids) - 1 and np.all(np.diff(vertex_ids) > 0)


def test_large_scan_is_covered(shared_meshes):
    mesh = trimesh.load(shared_meshes / "scans" / "iron.ply", process=False, force="mesh")
    graph = facet_graph(prepare(mesh).faces)
    result = pt.make_patches(graph, 20000, 4)
    _check_cover(graph, result, 20000, 4)
    assert len(result) < 2 * graph.n_node / 20000 + 2
