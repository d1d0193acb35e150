"""The CNR reader pairs files correctly; fresh noise and procedural shapes need no files."""

import numpy as np
import pytest

from jaxdenoise.datasets import CNRDataset, check_same_faces, default_meshes_dir, fresh_pairs, procedural_pairs
from jaxdenoise.io import save_mesh
from jaxdenoise.mesh import MeshError
from jaxdenoise.noise import add_noise

MESHES = default_meshes_dir()


def write_layout(root, sphere):
    for split in ("train", "test"):
        (root / split / "original").mkdir(parents=True)
        (root / split / "noisy").mkdir(parents=True)
    save_mesh(sphere, root / "train/original/ball.obj")
    save_mesh(add_noise(sphere, "n1", seed=0), root / "train/noisy/ball_n1.obj")
    save_mesh(add_noise(sphere, "n3", seed=0), root / "train/noisy/ball_n3.obj")
    save_mesh(sphere, root / "train/noisy/orphan_n2.obj")
    save_mesh(sphere, root / "test/original/cube.obj")


def test_reader_on_a_tmp_layout(tmp_path):
    import trimesh

    sphere = trimesh.creation.icosphere(2)
    write_layout(tmp_path, sphere)
    data = CNRDataset(tmp_path, "train")
    assert [(e.name, e.level) for e in data.entries] == [("ball", "n1"), ("ball", "n3")]
    assert [p.name for p in data.unpaired] == ["orphan_n2.obj"]
    pair = data[1]
    assert pair.level == "n3" and np.array_equal(pair.noisy.faces, pair.original.faces)
    assert len(CNRDataset(tmp_path, "train", levels=["n1"])) == 1
    fresh = list(data.fresh_pairs("n2", seed=5, draws=2))
    assert len(fresh) == 2 and not np.allclose(fresh[0].noisy.vertices, fresh[1].noisy.vertices)
    again = list(data.fresh_pairs("n2", seed=5, draws=2))
    np.testing.assert_array_equal(fresh[1].noisy.vertices, again[1].noisy.vertices)
    with pytest.raises(MeshError):
        check_same_faces(trimesh.creation.icosphere(1), sphere)
    # A misspelt mesh name (benchmarks' --test-meshes, --mesh) names what the split has.
    with pytest.raises(ValueError, match="no original named 'bal'.*ball"):
        list(data.fresh_pairs("n2", names=["bal"]))


@pytest.mark.skipif(MESHES is None, reason="shared meshes not found (set JAXDENOISE_MESHES)")
def test_reader_pairs_the_shared_files():
    train = CNRDataset(MESHES / "synthetic", "train")
    test = CNRDataset(MESHES / "synthetic", "test")
    assert [(e.name, e.level) for e in train.entries] == [("bunny", "n2"), ("fandisk", "n3"), ("julius", "n2")]
    assert [(e.name, e.level) for e in test.entries] == [("nicolo", "n2"), ("sharp_sphere", "n3")]
    assert len(train.originals) == 24 and len(test.originals) == 9 and not train.unpaired
    assert not set(train.originals) & set(test.originals)
    for pair in CNRDataset(MESHES / "synthetic", "test"):
        assert np.array_equal(pair.noisy.faces, pair.original.faces)


def test_procedural_and_fresh_pairs_share_faces_and_repeat_with_the_seed():
    pairs = procedural_pairs(3, "n2", seed=1, min_faces=1000, max_faces=1500)
    assert [p.name.split("_")[0] for p in pairs] == ["cad", "smooth", "detailed"]
    assert all(np.array_equal(p.noisy.faces, p.original.faces) for p in pairs)
    again = procedural_pairs(3, "n2", seed=1, min_faces=1000, max_faces=1500)
    np.testing.assert_array_equal(pairs[1].noisy.vertices, again[1].noisy.vertices)
    meshes = [(p.name, p.original) for p in pairs[:1]]
    fresh = fresh_pairs(meshes, "n1", draws=2)
    assert len(fresh) == 2 and not np.allclose(fresh[0].noisy.vertices, fresh[1].noisy.vertices)
