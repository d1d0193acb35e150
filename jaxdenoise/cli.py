"""The command line: ``jaxdenoise denoise IN OUT`` and ``jaxdenoise demo`` (also ``python -m jaxdenoise``).

Exit status 0 on success, 2 on bad input (a one-line error on stderr, no traceback).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

DESCRIPTION = """\
Remove noise from triangle meshes while keeping their sharp features, with the facet graph
network of Armando, Franco and Boyer (a learned normal filter, then Sun et al.'s vertex update).

examples:
  jaxdenoise denoise noisy.obj clean.ply            any format trimesh reads and writes
  jaxdenoise denoise scan.ply out.ply --weights my_model.msgpack --iterations 30
  jaxdenoise denoise noisy.obj paper.ply --iterations 60 --refinement none     the paper's pipeline
  jaxdenoise demo                                    make a noisy shape, denoise it, report
"""


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="jaxdenoise", description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")

    run = commands.add_parser("denoise", help="denoise one mesh file", description="Denoise one mesh file.")
    run.add_argument("input", type=Path, help="the noisy mesh (OBJ, OFF, PLY, STL)")
    run.add_argument("output", type=Path, help="where to write the result; the format follows the extension")
    _model_options(run)

    demo = commands.add_parser(
        "demo", help="denoise a generated noisy shape and print the error before and after",
        description="Make a CAD-like shape, add noise (n2: 0.2 mean edge lengths along the normals), denoise it, "
        "write the meshes and a picture (noisy, denoised, clean), and print the mean angular error of the face "
        "normals before and after.",
    )
    demo.add_argument("--out", type=Path, default=Path("jaxdenoise-demo"), help="folder for the meshes (default: %(default)s)")
    demo.add_argument("--faces", type=int, default=20_000, help="size of the shape (default: %(default)s)")
    demo.add_argument("--seed", type=int, default=0, help="shape and noise seed (default: %(default)s)")
    _model_options(demo)
    return parser


def _model_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--weights", type=Path, help="a model file (default: the weights bundled with the package)")
    parser.add_argument(
        "--iterations", type=int, default=None,
        help="vertex-update iterations (default: %d, chosen on the training meshes for the bundled model; "
        "the paper's is 60)" % _defaults().iterations,
    )
    parser.add_argument(
        "--patch-faces", type=int, default=None,
        help="meshes above this many faces are processed in overlapping patches, bounding memory (default: 120000)",
    )
    parser.add_argument(
        "--frame-averaging", choices=("none", "signs"), default=None,
        help="average the network over orientations of its frame: one pass (none), or the four sign choices "
        "of its principal axes (signs: four passes) (default: %s)" % _defaults().frame_averaging,
    )
    parser.add_argument(
        "--refinement", choices=_refinements(), default=None,
        help="after the vertex update, bilateral normal filtering and another vertex update, which smooths "
        "the roughness the network's normals leave and keeps creases (not in the paper): at one setting "
        "for every mesh (bilateral), or stronger on mostly flat CAD parts and lighter on curved ones "
        "(adaptive); or nothing (none: the paper's pipeline) (default: %s)" % _defaults().refinement,
    )


def _refinements():
    from jaxdenoise.options import REFINEMENTS

    return REFINEMENTS


def _defaults():
    from jaxdenoise.options import DenoiseOptions

    return DenoiseOptions()


def _options(args):
    from jaxdenoise.options import DenoiseOptions

    if args.iterations is not None and args.iterations < 0:
        raise ValueError(f"--iterations must be >= 0, got {args.iterations}")
    if args.patch_faces is not None and args.patch_faces < 100:
        raise ValueError(f"--patch-faces must be at least 100, got {args.patch_faces}")
    changes = {}
    if args.iterations is not None:
        changes["iterations"] = args.iterations
    if args.patch_faces is not None:
        changes["patch_faces"] = args.patch_faces
    if args.frame_averaging is not None:
        changes["frame_averaging"] = args.frame_averaging
    if args.refinement is not None:
        changes["refinement"] = args.refinement
    return DenoiseOptions(**changes)


def _model(args):
    from jaxdenoise import weights

    return weights.load(args.weights)


def _denoise(args) -> int:
    from jaxdenoise import io, pipeline

    options = _options(args)
    params, config = _model(args)
    noisy = io.load_mesh(args.input)
    start = time.perf_counter()
    print(f"denoising {args.input} ({len(noisy.faces)} faces)...", file=sys.stderr, flush=True)
    result = pipeline.denoise(noisy, params, config, options)
    io.save_mesh(result, args.output)
    print(f"wrote {args.output} in {time.perf_counter() - start:.1f} s", file=sys.stderr)
    return 0


def _demo(args) -> int:
    # The one command that needs the evaluation modules (shapes, noise, scores), loaded only here.
    from jaxdenoise import demo

    return demo.run(args.out, args.faces, args.seed, _options(args), *_model(args))


def main(argv=None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        return {"denoise": _denoise, "demo": _demo}[args.command](args)
    except (ValueError, OSError) as error:  # MeshError and WeightsError are ValueErrors
        print(f"jaxdenoise {args.command}: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
