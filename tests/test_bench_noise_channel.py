"""bench_noise_channel's readings: whole mesh and patch rows per input, a clean CAD mesh at zero,
the noise levels in order (strong noise above n3), real noisy files read too."""

import numpy as np
import pytest
import trimesh

from benchmarks import bench_noise_channel
from jaxdenoise import noise
from jaxdenoise.training import examples


def test_a_clean_box_reads_zero_and_the_levels_read_in_order_on_the_mesh_and_its_patch():
    box = trimesh.creation.box().subdivide().subdivide().subdivide()  # 768 faces, flat sides
    real = np.asarray(box.vertices) + noise.displacements(np.asarray(box.vertices), np.asarray(box.faces), 0.2, rng=5)
    m = examples.training_mesh("box", box, {"n2": trimesh.Trimesh(real, box.faces, process=False)}, category="cad")
    rows = bench_noise_channel.readings(m, patch_faces=400)
    inputs = ["clean", "n1", "n2", "n3", "0.5", "impulsive 1.0", "real n2"]
    for metric in ("noise_channel_whole_mesh", "noise_channel_patch"):
        values = {r["input"]: r["value"] for r in rows if r["metric"] == metric}
        assert list(values) == inputs
        assert values["clean"] == pytest.approx(0.0, abs=1e-6)
        assert 0 < values["n1"] < values["n2"] < values["n3"] < values["0.5"]
    assert all(r["patch_faces"] == 400 for r in rows if r["metric"] == "noise_channel_patch")


def test_a_patch_size_below_one_is_refused(capsys):
    with pytest.raises(SystemExit) as stop:
        bench_noise_channel.main(["--patch-faces", "0"])
    assert stop.value.code == 2 and "at least 1" in capsys.readouterr().err
