"""``jaxdenoise.demo``: a small noisy shape denoised by an untrained tiny network, its files and report."""

import struct

import jax
import numpy as np
import trimesh

from jaxdenoise import demo, pipeline, unet
from tests.helpers import TINY


def test_the_demo_writes_the_three_meshes_and_a_picture_and_reports_the_errors(tmp_path, capsys):
    params = unet.init_params(jax.random.key(0), TINY)
    out = tmp_path / "demo"
    assert demo.run(out, 800, 1, pipeline.DenoiseOptions(iterations=3), params, TINY) == 0
    meshes = {name: trimesh.load(out / f"{name}.ply", process=False) for name in ("clean", "noisy", "denoised")}
    assert 700 < len(meshes["clean"].faces) < 900
    for m in meshes.values():
        np.testing.assert_array_equal(m.faces, meshes["clean"].faces)
    assert not np.allclose(meshes["noisy"].vertices, meshes["clean"].vertices)
    assert not np.allclose(meshes["denoised"].vertices, meshes["noisy"].vertices)
    picture = (out / "noisy-denoised-clean.png").read_bytes()
    # Noisy, denoised and clean side by side: three 400-pixel renders and two 8-pixel gaps.
    assert picture.startswith(b"\x89PNG") and struct.unpack(">II", picture[16:24]) == (3 * 400 + 2 * 8, 400)
    report = capsys.readouterr().out
    assert f"meshes and noisy-denoised-clean.png written to {out}/" in report
    assert "mean angular error of face normals: noisy" in report and "deg -> denoised" in report
