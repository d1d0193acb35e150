"""``jaxdenoise demo``: make a noisy CAD-like shape, denoise it, write the meshes and a picture,
and print the mean angular error before and after. Evaluation code (procedural shapes, noise,
metrics, rendering), kept apart from the product modules, which never import it."""

from __future__ import annotations

from pathlib import Path

from jaxdenoise import io, metrics, noise, pipeline, procedural, render


def run(out: Path, faces: int, seed: int, options: pipeline.DenoiseOptions, params, config) -> int:
    _, clean = procedural.procedural_mesh("cad", n_faces=faces, seed=seed)
    noisy = noise.add_noise(clean, "n2", seed=seed)
    result = pipeline.denoise(noisy, params, config, options)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for name, m in (("clean", clean), ("noisy", noisy), ("denoised", result)):
        io.save_mesh(m, out / f"{name}.ply")
    picture = render.side_by_side(*(render.render(m.vertices, m.faces, 400) for m in (noisy, result, clean)))
    render.write_png(out / "noisy-denoised-clean.png", picture)
    before, after = metrics.mean_angular_error(noisy, clean), metrics.mean_angular_error(result, clean)
    print(f"shape: {len(clean.faces)} faces; meshes and noisy-denoised-clean.png written to {out}/")
    print(f"mean angular error of face normals: noisy {before:.2f} deg -> denoised {after:.2f} deg")
    return 0
