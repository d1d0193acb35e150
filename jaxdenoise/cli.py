"""The command line: ``jaxdenoise denoise``, ``demo`` and ``info`` (also ``python -m jaxdenoise``).

Every argument and output path is checked before numpy, trimesh or JAX is imported, so help,
``--version`` and refusals answer at once. Exit status: 0 on success, 1 when some files of a
batch failed, 2 on an error (one line ``jaxdenoise COMMAND: error: ...`` on stderr, never a
traceback), 130 on Ctrl-C.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from jaxdenoise import __version__
from jaxdenoise.options import MESH_FORMATS, check_output_folder, check_output_path, mesh_format, point3

DESCRIPTION = """\
Remove noise from triangle meshes while keeping their sharp features, with the facet graph
network of Armando, Franco and Boyer (a learned normal filter, then Sun et al.'s vertex update).

examples:
  jaxdenoise denoise noisy.obj clean.ply            OBJ, OFF, PLY or STL in and out
  jaxdenoise denoise scans/ denoised/ --recursive   every mesh in a folder, names kept
  jaxdenoise denoise a.obj b.ply -o out/ --format ply
  cat noisy.obj | jaxdenoise denoise - - --format obj > clean.obj
  jaxdenoise denoise noisy.obj paper.ply --iterations 60 --refinement none     the paper's pipeline
  jaxdenoise denoise scan.ply out.ply --camera 0,0,0   a depth-map scan: vertices move along their rays
  jaxdenoise demo                                    make a noisy shape, denoise it, report
  jaxdenoise info                                    versions, devices, the bundled model
"""

DENOISE_DESCRIPTION = """\
Denoise mesh files: IN OUT (one file; '-' is standard input or output, with --format),
INDIR OUTDIR (every mesh in a folder), or IN... -o OUTDIR. Files are read as they are: vertices
and faces keep their order and number (duplicates and unused vertices included), polygons are
split into triangles (fans around their first corner). The output has the input's faces in the
input's order; coordinates are written exactly in OBJ, OFF and PLY (STL holds float32).
"""

# Ranges of the options; a value outside is refused before any work, with the range.
MAX_ITERATIONS = 10_000
# Each patch carries a halo of ``halo_rings`` rings around its core; below this many faces a
# patch is mostly halo and the mesh is cut into very many patches.
MIN_PATCH_FACES = 2_000
DEMO_FACES = (500, 2_000_000)

INTERRUPTED = 130


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage block)."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _integer(low: int, high: int | None = None):
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or value < low or (high is not None and value > high):
            allowed = f"from {low:,} to {high:,}" if high is not None else f"at least {low:,}"
            raise argparse.ArgumentTypeError(f"must be an integer {allowed}, got {text!r}")
        return value

    parse.__name__ = "integer"
    return parse


def _format_name(text: str) -> str:
    try:
        return mesh_format("-", text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def _point(name: str, nonzero: bool = False):
    def parse(text: str) -> tuple[float, float, float]:
        try:
            return point3(name, text, nonzero)
        except ValueError as error:
            raise argparse.ArgumentTypeError(str(error)) from None

    parse.__name__ = "X,Y,Z"
    return parse


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="jaxdenoise", description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"jaxdenoise {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")

    run = commands.add_parser("denoise", help="denoise mesh files, folders or standard input",
                              description=DENOISE_DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    run.add_argument("paths", nargs="+", metavar="PATH",
                     help="IN OUT, INDIR OUTDIR, or inputs (files or folders) with -o OUTDIR; '-' for standard input/output")
    run.add_argument("-o", "--output-dir", type=Path, metavar="OUTDIR",
                     help="write every input into this folder (created if missing), names kept")
    run.add_argument("--format", type=_format_name, metavar="EXT",
                     help="obj, off, ply or stl: the format of '-' (standard input or output), and of the outputs "
                          "(default: the output's extension; in a batch, the input's)")
    run.add_argument("--recursive", action="store_true", help="take meshes in subfolders of input folders too")
    run.add_argument("--skip-existing", action="store_true",
                     help="skip inputs whose output exists (outputs appear whole or not at all, so this resumes a batch)")
    run.add_argument("--force", action="store_true", help="allow overwriting an input file with its output")
    run.add_argument("-v", "--verbose", action="store_true",
                     help="print the JAX backend and devices, the model file and its sha256, faces, patches and stage times")
    # A scan from one depth map knows each vertex across its viewing ray (paper 7.3).
    rays = run.add_mutually_exclusive_group()
    rays.add_argument("--view-direction", type=_point("view direction", nonzero=True), metavar="X,Y,Z",
                      help="a scan seen along this direction (in the mesh's coordinates): every vertex moves "
                           "along it only")
    rays.add_argument("--camera", type=_point("camera"), metavar="X,Y,Z",
                      help="a scan from a camera at this point (in the mesh's coordinates): every vertex moves "
                           "only along the ray from the camera through it")
    _model_options(run)

    demo = commands.add_parser(
        "demo", help="denoise a generated noisy shape and print the error before and after",
        description="Make a CAD-like shape, add noise (n2: 0.2 mean edge lengths along the normals), denoise it, "
        "write the meshes and a picture (noisy, denoised, clean), and print the mean angular error of the face "
        "normals before and after.",
    )
    demo.add_argument("--out", type=Path, default=Path("jaxdenoise-demo"), help="folder for the meshes (default: %(default)s)")
    demo.add_argument("--faces", type=_integer(*DEMO_FACES), default=20_000,
                      help=f"size of the shape, {DEMO_FACES[0]:,} to {DEMO_FACES[1]:,} (default: %(default)s)")
    demo.add_argument("--seed", type=_integer(0), default=0, help="shape and noise seed, >= 0 (default: %(default)s)")
    _model_options(demo)

    commands.add_parser("info", help="print versions, the JAX backend and devices, the bundled model and the cache folder",
                        description="Print the versions of jaxdenoise and its libraries, the JAX backend and devices, "
                        "a summary of the bundled model and the compilation-cache folder.")
    return parser


def _model_options(parser: argparse.ArgumentParser) -> None:
    from jaxdenoise.options import DENOISE_ITERATIONS, FRAME_AVERAGING, MODELS, REFINEMENTS, DenoiseOptions

    defaults = DenoiseOptions()
    chosen = parser.add_mutually_exclusive_group()
    chosen.add_argument("--weights", type=Path, help="a model file (default: the model bundled with the package)")
    chosen.add_argument("--model", choices=MODELS, default="default",
                        help="a bundled model: default, or scan (fine-tuned on simulated depth-camera scans; on "
                             "those the default scores as well, benchmarks/results/scans_gt.json) (default: default)")
    parser.add_argument(
        "--iterations", type=_integer(0, MAX_ITERATIONS), default=None,
        help=f"vertex-update iterations, 0 to {MAX_ITERATIONS:,} (default: {DENOISE_ITERATIONS}, chosen on the "
             "training meshes for the bundled model; the paper's is 60)",
    )
    parser.add_argument(
        "--patch-faces", type=_integer(MIN_PATCH_FACES), default=None,
        help=f"meshes above this many faces are processed in overlapping patches, bounding memory; at least "
             f"{MIN_PATCH_FACES:,} (default: {defaults.patch_faces})",
    )
    parser.add_argument(
        "--frame-averaging", choices=FRAME_AVERAGING, default=None,
        help="average the network over orientations of its frame: one pass (none), or the four sign choices "
        f"of its principal axes (signs: four passes) (default: {defaults.frame_averaging})",
    )
    parser.add_argument(
        "--refinement", choices=REFINEMENTS, default=None,
        help="after the vertex update, bilateral normal filtering and another vertex update, which smooths "
        "the roughness the network's normals leave and keeps creases (not in the paper): at one setting "
        "for every mesh (bilateral), or stronger on mostly flat CAD parts and lighter on curved ones "
        f"(adaptive); or nothing (none: the paper's pipeline) (default: {defaults.refinement})",
    )


def _options(args):
    from jaxdenoise.options import DenoiseOptions

    names = {"iterations": "iterations", "patch_faces": "patch_faces",
             "frame_averaging": "frame_averaging", "refinement": "refinement",
             "view_direction": "view_direction", "camera": "camera"}
    # The demo has no viewing rays: getattr's default stands for an option its parser lacks.
    return DenoiseOptions(**{field: getattr(args, arg, None) for arg, field in names.items()
                             if getattr(args, arg, None) is not None})


def _check_weights(args) -> None:
    if args.weights is not None and not args.weights.is_file():
        raise ValueError(f"no weights file at {args.weights}")


def _routed(args) -> bool:
    """Whether the command runs the bundled default, which denoise routes by each input's noise
    reading (:mod:`jaxdenoise.routing`), rather than one named network."""
    return args.weights is None and args.model == "default"


def _network(args) -> tuple:
    """``(params, config)`` for denoise: ``(None, None)`` for the routed default (denoise loads its
    route's networks as it needs them), else the named model file or bundled model."""
    from jaxdenoise import weights

    return (None, None) if _routed(args) else weights.load(args.weights, args.model)


# ----------------------------------------------------------------------------------- the plan


STDIO = "-"


@dataclass(frozen=True)
class Job:
    """One file to denoise: where it comes from and goes, and in which formats."""

    source: str  # a path, or "-" for standard input
    target: str  # a path, or "-" for standard output
    source_format: str
    target_format: str


def _mesh_files(folder: Path, recursive: bool, exclude: Path | None) -> list[Path]:
    walk = folder.rglob("*") if recursive else folder.iterdir()
    found = []
    for path in walk:
        relative = path.relative_to(folder)
        if any(part.startswith(".") for part in relative.parts) or path.suffix.lower() not in MESH_FORMATS:
            continue  # hidden files (our own temporary files among them) and non-meshes
        if exclude is not None and exclude != folder and exclude in path.parents:
            continue  # outputs of an earlier run inside the input folder
        if path.is_file():
            found.append(path)
    return sorted(found)


def _plan(args) -> tuple[list[Job], list[Job], bool]:
    """``(jobs to run, jobs skipped by --skip-existing, whether this is a batch)``, every output
    checked; a ValueError on arguments that name no valid work."""
    paths = args.paths
    if args.output_dir is not None:
        return (*_batch(args, [Path(p) for p in paths], args.output_dir), True)
    if len(paths) == 1:
        raise ValueError("no output given: write 'jaxdenoise denoise IN OUT', or name a folder with -o OUTDIR")
    if len(paths) > 2:
        raise ValueError(f"{len(paths)} paths given: for several inputs name the output folder with -o OUTDIR")
    source, target = paths
    if source != STDIO and Path(source).is_dir():
        if target == STDIO:
            raise ValueError("a folder of meshes cannot go to standard output; name an output folder")
        return (*_batch(args, [Path(source)], Path(target)), True)
    if source == STDIO:
        if args.format is None:
            raise ValueError("reading standard input ('-') needs --format EXT (one of obj, off, ply, stl)")
        source_format = args.format
    else:
        if not Path(source).exists():
            raise ValueError(f"no mesh file at {source}")
        source_format = mesh_format(source)
    if target == STDIO:
        if args.format is None:
            raise ValueError("writing standard output ('-') needs --format EXT (one of obj, off, ply, stl)")
        job = Job(source, target, source_format, args.format)
    else:
        if Path(target).is_dir():
            raise ValueError(f"{target}: is a folder; name the output file, or write -o {target} for a folder")
        # With '-' as input, --format names the input's format; the output's is its extension.
        file_type = None if source == STDIO else args.format
        target_format = check_output_path(target, file_type, None if source == STDIO else source, args.force)
        job = Job(source, target, source_format, target_format)
    skipped = args.skip_existing and target != STDIO and Path(target).exists()
    return ([], [job], False) if skipped else ([job], [], False)


def _batch(args, inputs: list[Path], out_dir: Path) -> tuple[list[Job], list[Job]]:
    check_output_folder(out_dir)
    jobs: list[Job] = []
    resolved_out = Path(os.path.abspath(out_dir))
    for source in inputs:
        if str(source) == STDIO:
            raise ValueError("'-' (standard input) cannot be one of several inputs; give it alone: jaxdenoise denoise - OUT")
        if source.is_dir():
            files = _mesh_files(Path(os.path.abspath(source)), args.recursive, resolved_out)
            if not files:
                more = "" if args.recursive else " (--recursive takes subfolders too)"
                raise ValueError(f"{source}: no mesh files ({', '.join(MESH_FORMATS)}) in this folder{more}")
            pairs = [(source / relative, relative) for relative in (f.relative_to(os.path.abspath(source)) for f in files)]
        elif source.is_file():
            pairs = [(source, Path(source.name))]
        else:
            raise ValueError(f"no mesh file or folder at {source}")
        for path, relative in pairs:
            source_format = mesh_format(path)
            target_format = args.format or source_format
            target = out_dir / relative.with_suffix(target_format)
            if Path(os.path.abspath(target)) == Path(os.path.abspath(path)) and not args.force:
                raise ValueError(f"{target}: would overwrite its input; choose another output folder or pass --force")
            jobs.append(Job(str(path), str(target), source_format, target_format))
    seen: dict[str, str] = {}
    for job in jobs:
        if job.target in seen:
            raise ValueError(f"{seen[job.target]} and {job.source} would both be written to {job.target}")
        seen[job.target] = job.source
    if args.skip_existing:
        return [j for j in jobs if not Path(j.target).exists()], [j for j in jobs if Path(j.target).exists()]
    return jobs, []


# ------------------------------------------------------------------------------------ running


class _Report:
    """What the user sees on stderr: one line per file, a progress bar over files on a terminal.

    The bar is rich's (a dependency of flax; it handles terminal widths, redraws and lines
    printed above the bar, which a hand-written bar gets wrong); nothing is drawn when stderr
    is not a terminal, so logs and pipes get the plain lines only.
    """

    def __init__(self, total: int, verbose: bool):
        self.verbose = verbose
        self.progress = None
        self.task = None
        self.patch_task = None
        self.total = total
        if sys.stderr.isatty():
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

            self.progress = Progress(
                SpinnerColumn(), TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                TimeElapsedColumn(), console=Console(stderr=True, highlight=False), transient=True,
            )

    def __enter__(self):
        if self.progress is not None:
            self.progress.start()
            self.task = self.progress.add_task("starting", total=self.total)
        return self

    def __exit__(self, *exc):
        if self.progress is not None:
            self.progress.stop()
        return False

    def line(self, text: str) -> None:
        if self.progress is not None:
            self.progress.console.print(text, markup=False, highlight=False, soft_wrap=True)
        else:
            print(text, file=sys.stderr, flush=True)

    def detail(self, text: str) -> None:
        if self.verbose:
            self.line(text)

    def stage(self, text: str) -> None:
        if self.progress is not None:
            self.progress.update(self.task, description=text)

    def advance(self) -> None:
        if self.progress is not None:
            self.progress.advance(self.task)

    def patches(self, done: int, total: int) -> None:
        """A second bar, over the patches of a mesh cut into several; gone when the mesh is done."""
        if self.progress is None or total < 2:
            return
        if self.patch_task is None:
            self.patch_task = self.progress.add_task("  network, by patch", total=total)
        self.progress.update(self.patch_task, completed=done, total=total)

    def end_patches(self) -> None:
        if self.patch_task is not None:
            self.progress.remove_task(self.patch_task)
            self.patch_task = None


class _StageClock:
    """The wall time of each stage of one ``denoise`` call, from its progress events (for ``-v``)."""

    def __init__(self, report: _Report):
        self.report = report
        self.last = time.perf_counter()
        self.seconds: dict[str, float] = {}

    def __call__(self, stage: str, done: int, total: int) -> None:
        now = time.perf_counter()
        self.seconds[stage] = self.seconds.get(stage, 0.0) + now - self.last
        self.last = now
        if stage == "network":
            self.report.patches(done, total)

    def summary(self) -> str:
        return ", ".join(f"{stage} {seconds:.2f} s" for stage, seconds in self.seconds.items())


@contextlib.contextmanager
def _stdout_kept_for_mesh(needed: bool):
    """While a mesh goes to standard output, everything else that would print there (Python or
    native code) goes to stderr; yields the binary stream the mesh is written to."""
    if not needed:
        yield None
        return
    try:
        sys.stdout.flush()
        saved = os.dup(1)
    except (OSError, ValueError, AttributeError):  # no real descriptor (an embedding, a test)
        stream = sys.stdout.buffer if hasattr(sys.stdout, "buffer") else sys.stdout
        with contextlib.redirect_stdout(sys.stderr):
            yield stream
        return
    os.dup2(2, 1)
    try:
        with open(saved, "wb", closefd=False) as stream, contextlib.redirect_stdout(sys.stderr):
            yield stream
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def _count_patches(mesh_in, options) -> int:
    from jaxdenoise import facet_graph, mesh, patches

    if len(mesh_in.faces) <= options.patch_faces:
        return 1
    prepared = mesh.prepare(mesh_in)
    graph = facet_graph.facet_graph(prepared.faces, kind=options.graph_kind)
    return len(patches.make_patches(graph, options.patch_faces, options.halo_rings, seed=options.seed))


def _denoise(args) -> int:
    options = _options(args)
    _check_weights(args)
    jobs, skipped, batch = _plan(args)
    single = not batch
    for job in skipped:
        print(f"{job.source}: skipped, {job.target} exists", file=sys.stderr)
    if not jobs:
        print(f"nothing to do: {len(skipped)} skipped", file=sys.stderr)
        return 0
    start = time.perf_counter()
    to_stdout = any(job.target == STDIO for job in jobs)
    done = failed = 0
    with _stdout_kept_for_mesh(to_stdout) as stdout, _Report(len(jobs), args.verbose) as report:
        report.stage("loading JAX and the model")
        import jax

        from jaxdenoise import io, pipeline, weights

        routed = _routed(args)
        params, config = _network(args)
        setup = time.perf_counter() - start
        report.detail(f"jaxdenoise {__version__}, JAX {jax.__version__}: backend {jax.default_backend()}, "
                      f"devices {', '.join(str(d) for d in jax.devices())}")
        if routed:
            report.detail(f"model: the bundled default, routed by the noise reading; import {setup:.2f} s")
        else:
            model = str(args.weights) if args.weights is not None else f"the bundled {weights.BUNDLED_MODELS[args.model]}"
            report.detail(f"model: {model}, sha256 {weights.sha256(args.weights, args.model)}; "
                          f"import and load {setup:.2f} s")
        for job in jobs:
            try:
                _one(job, params, config, options, io, pipeline, report, stdout)
                done += 1
            except (ValueError, OSError) as error:  # MeshError and WeightsError are ValueErrors
                if single:
                    raise
                failed += 1
                report.line(f"{job.source}: failed: {_one_line(error)}")
            except Exception as error:  # a bug, not the input's fault: report it and go on
                if single or args.verbose:
                    raise
                failed += 1
                report.line(f"{job.source}: failed: internal error ({type(error).__name__}: {_one_line(error)})")
            report.advance()
    if not single:
        print(f"{done} done, {len(skipped)} skipped, {failed} failed in {time.perf_counter() - start:.1f} s",
              file=sys.stderr)
    return 1 if failed else 0


def _one(job: Job, params, config, options, io, pipeline, report: _Report, stdout) -> None:
    name = Path(job.source).name if job.source != STDIO else "standard input"
    report.stage(f"reading {name}")
    t0 = time.perf_counter()
    if job.source == STDIO:
        noisy = io.load_mesh_bytes(sys.stdin.buffer.read(), job.source_format, "<stdin>")
    else:
        noisy = io.load_mesh(job.source, job.source_format)
    t1 = time.perf_counter()
    if report.verbose:
        report.detail(f"{job.source}: {len(noisy.faces)} faces, {len(noisy.vertices)} vertices, "
                      f"{_count_patches(noisy, options)} patch(es) of at most {options.patch_faces} faces")
    report.stage(f"denoising {name} ({len(noisy.faces):,} faces)")
    t2 = time.perf_counter()
    clock = _StageClock(report)
    try:
        result = pipeline.denoise(noisy, params, config, options, progress=clock)
    finally:
        report.end_patches()
    t3 = time.perf_counter()
    report.stage(f"writing {name}")
    if job.target == STDIO:
        stdout.write(io.mesh_bytes(result, job.target_format))
        stdout.flush()
    else:
        Path(job.target).parent.mkdir(parents=True, exist_ok=True)
        io.save_mesh(result, job.target, job.target_format)
    t4 = time.perf_counter()
    target = "standard output" if job.target == STDIO else job.target
    report.line(f"{job.source} -> {target}: {len(noisy.faces):,} faces in {t4 - t0:.1f} s")
    report.detail(f"  load {t1 - t0:.2f} s, denoise {t3 - t2:.2f} s ({clock.summary()}), write {t4 - t3:.2f} s")


def _demo(args) -> int:
    options = _options(args)
    _check_weights(args)
    check_output_folder(args.out)
    for name in ("clean.ply", "noisy.ply", "denoised.ply", "noisy-denoised-clean.png"):
        if (args.out / name).is_dir():
            raise ValueError(f"{args.out / name}: is a folder; the demo writes a file there")
    # The one command that needs the evaluation modules (shapes, noise, scores), loaded only here.
    from jaxdenoise import demo

    return demo.run(args.out, args.faces, args.seed, options, *_network(args))


def _model_card_summary() -> list[str]:
    from importlib import resources

    card = resources.files("jaxdenoise").joinpath("weights", "MODEL_CARD.md")
    if not card.is_file():
        return []
    lines = [line.strip() for line in card.read_text().splitlines()]
    title = next((line.lstrip("# ") for line in lines if line.startswith("# ")), "")
    first = next((line for line in lines if line and not line.startswith("#")), "")
    return [f"  {title}: {first}" if title else f"  {first}"]


def _info(args) -> int:
    import platform

    import jax
    import numpy
    import trimesh

    from jaxdenoise import pipeline, weights

    print(f"jaxdenoise {__version__} (python {platform.python_version()})")
    print(f"jax {jax.__version__}, numpy {numpy.__version__}, trimesh {trimesh.__version__}")
    print(f"backend: {jax.default_backend()}; devices: {', '.join(str(d) for d in jax.devices())}")
    if weights.bundled_bytes() is None:
        print("bundled model: none in this version")
    else:
        _, config = weights.bundled_model()
        print(f"bundled model: model.msgpack, sha256 {weights.sha256()}")
        from jaxdenoise import refinement, routing

        low = 0.0
        for route in routing.ROUTES:  # the default's routes by noise reading, each with its refinement
            rule = "denoise's" if route.adaptive is refinement.ADAPTIVE else "its own"
            print(f"  route {route.name}: readings {low:g} to {route.below:g}: {' then '.join(route.files)}; "
                  f"{rule} adaptive refinement (flat-share threshold {route.adaptive['threshold']:.3f})")
            low = route.below
        print(f"  network: m={config.m}, widths {list(config.widths)}, head width {config.head_width}, "
              f"frame {config.frame}, multi-scale {config.multi_scale}")
        for line in _model_card_summary():
            print(line)
    for name in weights.BUNDLED_MODELS:
        if name != "default" and weights.bundled_bytes(name) is not None:
            print(f"bundled model {name!r} (--model {name}): {weights.BUNDLED_MODELS[name]}, "
                  f"sha256 {weights.sha256(model=name)}")
    cache = pipeline.enable_compilation_cache()
    print(f"compilation cache: {cache if cache is not None else 'off'} (JAXDENOISE_CACHE moves it; 'off' disables it)")
    return 0


def _one_line(error: BaseException) -> str:
    return " ".join(str(error).split()) or type(error).__name__


_POINT_OPTIONS = ("--view-direction", "--camera")
_NEGATIVE_POINT = re.compile(r"-[^,\s]*,[^,\s]+,[^,\s]+")


def _joined_negative_points(argv: list[str]) -> list[str]:
    """``--camera -1,0,0`` as ``--camera=-1,0,0``: argparse takes a value that starts with '-'
    and is not a plain number for another option, and refuses the command."""
    out, i = [], 0
    while i < len(argv):
        if argv[i] in _POINT_OPTIONS and i + 1 < len(argv) and _NEGATIVE_POINT.fullmatch(argv[i + 1]):
            out.append(f"{argv[i]}={argv[i + 1]}")
            i += 2
        else:
            out.append(argv[i])
            i += 1
    return out


def main(argv=None) -> int:
    parser = _parser()
    args = parser.parse_args(_joined_negative_points(sys.argv[1:] if argv is None else [str(a) for a in argv]))
    if args.command is None:
        parser.print_help()
        return 0
    command = {"denoise": _denoise, "demo": _demo, "info": _info}[args.command]
    try:
        with _warnings_on_one_line(args.command):
            return command(args)
    except KeyboardInterrupt:
        print(f"jaxdenoise {args.command}: interrupted", file=sys.stderr)
        return INTERRUPTED
    except BrokenPipeError:
        with contextlib.suppress(OSError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), 1)
        print(f"jaxdenoise {args.command}: error: standard output was closed", file=sys.stderr)
        return 2
    except (ValueError, OSError) as error:  # MeshError and WeightsError are ValueErrors
        print(f"jaxdenoise {args.command}: error: {_one_line(error)}", file=sys.stderr)
        return 2
    except Exception as error:
        if getattr(args, "verbose", False):
            import traceback

            traceback.print_exc()
        print(f"jaxdenoise {args.command}: error: internal error ({type(error).__name__}: {_one_line(error)}); "
              "rerun with -v for the traceback", file=sys.stderr)
        return 2


@contextlib.contextmanager
def _warnings_on_one_line(command: str):
    """Python warnings (STL precision, a mesh returned unchanged) as one line each on stderr."""
    import warnings

    def show(message, category, filename, lineno, file=None, line=None):
        print(f"jaxdenoise {command}: warning: {_one_line(message)}", file=sys.stderr)

    with warnings.catch_warnings():
        warnings.showwarning = show
        yield


if __name__ == "__main__":
    sys.exit(main())
