"""Experiment configurations, one module each in this folder, each with a ``get_config()``:

    test          seconds, for the test suite
    default       the CPU-sized run of ``python -m experiments.synthetic`` (minutes on 2 cores)
    paper         the reference's training setting on the CNR training meshes
    bundled       the network bundled with the package and the stages that trained it
    scans         the bundled network with the border channel, fine-tuned with simulated scans
    cascade       a second stage for the bundled model, trained on what the bundled model leaves
    unregistered  the CPU-sized run of ``python -m experiments.unregistered``

Any field can be changed from the command line with ``--set PATH=VALUE`` (frozen dataclasses,
e.g. ``--set train.steps=100 --set train.network.frame=none``); :func:`override` applies them.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import pkgutil
import types
import typing
from dataclasses import dataclass
from pathlib import Path

from jaxdenoise.training import TrainConfig



@dataclass(frozen=True)
class ExperimentConfig:
    """A training run and its evaluation.

    Attributes:
      train: the training run (:class:`jaxdenoise.train.TrainConfig`).
      data: a CNR-layout folder (``train/`` is trained on, ``test/`` evaluated on), or None for
        procedural shapes (:mod:`jaxdenoise.procedural`), which need no files.
      procedural_train, procedural_test: procedural meshes in each split.
      procedural_train_faces, procedural_test_faces: ``(min, max)`` target face counts.
      procedural_seed: the training shapes' seed; the test shapes use ``procedural_seed + 1``.
      validation_meshes: training meshes held back for validation.
      test_levels: noise levels evaluated; a real noisy file is used where one exists, fresh
        seeded noise otherwise.
      test_names: evaluate only these test meshes (None: all).
      baselines: the classic methods compared (None: every available one).
      tune_grid: ``"small"`` (a few points per baseline, see ``experiments.evaluation``) or
        ``"full"`` (each baseline's documented grid).
      tune_meshes: training meshes (the smallest ones) whose fresh noisy versions tune the
        baselines, at each level.
      vertex_iterations: vertex-update iterations after the network (paper 6.3: 60).
      inference_patch_faces: inference patch size (``DenoiseOptions.patch_faces``).
      scan_views: simulated depth-camera scans of each training mesh (:mod:`jaxdenoise.scans`,
        one noise draw each) added to the training mix, and of each held-back mesh to the
        validation; 0: none.
    """

    train: TrainConfig = TrainConfig()
    data: str | None = None
    procedural_train: int = 9
    procedural_test: int = 6
    procedural_train_faces: tuple[int, int] = (12_000, 30_000)
    procedural_test_faces: tuple[int, int] = (5_000, 10_000)
    procedural_seed: int = 0
    validation_meshes: int = 1
    test_levels: tuple[str, ...] = ("n1", "n2", "n3")
    test_names: tuple[str, ...] | None = None
    baselines: tuple[str, ...] | None = ("bilateral", "laplacian", "taubin", "hc")
    tune_grid: str = "small"
    tune_meshes: int = 2
    vertex_iterations: int = 60
    inference_patch_faces: int = 120_000
    scan_views: int = 0

    def replace(self, **changes) -> "ExperimentConfig":
        return dataclasses.replace(self, **changes)

    def replace_train(self, **changes) -> "ExperimentConfig":
        return dataclasses.replace(self, train=self.train.replace(**changes))


def names() -> list[str]:
    """The configurations in this folder."""
    return sorted(m.name for m in pkgutil.iter_modules([str(Path(__file__).parent)]) if not m.name.startswith("_"))


def get_config(name: str) -> ExperimentConfig:
    """The configuration of ``experiments/configs/NAME.py``."""
    if name not in names():
        raise ValueError(f"unknown configuration {name!r}; expected one of {', '.join(names())}")
    return importlib.import_module(f"experiments.configs.{name}").get_config()


def _parse(text: str, kind, current, path: str):
    """``text`` as a value of the field's annotated type ``kind`` (``current`` breaks ties)."""
    origin = typing.get_origin(kind)
    if origin in (typing.Union, types.UnionType):
        options = [k for k in typing.get_args(kind) if k is not type(None)]
        if text.lower() == "none":
            return None
        return _parse(text, options[0], current, path)
    if origin is tuple or kind is tuple:
        item = (typing.get_args(kind) or (str,))[0]
        return tuple(_parse(part.strip(), item, None, path) for part in text.split(",") if part.strip())
    try:
        if kind is bool:
            if text.lower() not in ("true", "false", "1", "0"):
                raise ValueError(text)
            return text.lower() in ("true", "1")
        if kind in (int, float, str):
            return kind(text)
    except ValueError:
        raise ValueError(f"--set {path}={text}: not a value of type {kind.__name__}") from None
    raise ValueError(f"--set {path}: a {kind} cannot be set from the command line")


def override(config, assignment: str):
    """``config`` (a frozen dataclass) with one ``PATH=VALUE`` applied, ``PATH`` a dotted field
    path such as ``train.network.frame``; the value is parsed as the field's type."""
    return override_all(config, [assignment])


def override_all(config, assignments):
    """``config`` with every ``PATH=VALUE`` of ``assignments`` applied (a later one of the same path
    wins), those of one group of fields in one replacement: fields that must agree, such as
    ``train.network.noise_channel`` and ``train.network.in_features``, change together."""
    changes = {}
    for assignment in assignments:
        path, sep, text = assignment.partition("=")
        if not sep:
            raise ValueError(f"--set needs PATH=VALUE, got {assignment!r}")
        changes[path.strip()] = text
    return _apply(config, changes, "")


def _apply(config, changes: dict, prefix: str):
    fields = {f.name: f for f in dataclasses.fields(config)}
    direct, nested = {}, {}
    for path, text in changes.items():
        head, _, rest = path.partition(".")
        if head not in fields:
            raise ValueError(f"--set {prefix}{path}: {type(config).__name__} has no field {head!r} "
                             f"(fields: {', '.join(fields)})")
        if rest:
            nested.setdefault(head, {})[rest] = text
        else:
            direct[head] = text
    hints = typing.get_type_hints(type(config))
    values = {head: _parse(text.strip(), hints[head], getattr(config, head), prefix + head)
              for head, text in direct.items()}
    for head, group in nested.items():
        current = values.get(head, getattr(config, head))
        if not dataclasses.is_dataclass(current):
            raise ValueError(f"--set {prefix}{head}.{next(iter(group))}: {head} is not a group of fields")
        values[head] = _apply(current, group, f"{prefix}{head}.")
    return dataclasses.replace(config, **values)


def multiscale_schedules(text: str) -> list[tuple[int, int, int]]:
    """``"80-20-20,20-20-60"`` -> ``[(80, 20, 20), (20, 20, 60)]``: iterations per level, coarsest
    first, each a whole number >= 0 and the finest level's >= 1 (the result must fit the faces)."""
    out = []
    for item in text.split(","):
        try:
            counts = tuple(int(c) for c in item.split("-"))
        except ValueError:
            raise argparse.ArgumentTypeError(f"a schedule is three whole numbers like 80-20-20, got {item!r}") from None
        if len(counts) != 3 or min(counts) < 0 or counts[-1] < 1:
            raise argparse.ArgumentTypeError(
                f"a schedule is three whole numbers >= 0, coarsest first, the last >= 1; got {item!r}")
        out.append(counts)
    return out


def add_common_arguments(parser, workdir: str, config: str = "default") -> None:
    """The options every experiment program takes: configuration, data, work folder, overrides."""
    parser.add_argument("--config", choices=names(), default=config,
                        help="a configuration of experiments/configs (default: %(default)s)")
    parser.add_argument("--data", help="a CNR-layout folder (e.g. ../shared/meshes/synthetic); default: procedural")
    parser.add_argument("--procedural", action="store_true", help="procedural shapes even where the config names data")
    parser.add_argument("--workdir", default=workdir)
    parser.add_argument("--steps", type=int, help="override the number of training steps (of each network)")
    parser.add_argument("--levels", nargs="+", help="test noise levels (e.g. n2)")
    parser.add_argument("--set", action="append", default=[], metavar="PATH=VALUE",
                        help="change any field of the configuration, e.g. train.steps=100 or "
                             "train.network.frame=none (repeatable)")
    group = parser.add_argument_group("devices and hosts (training)")
    group.add_argument("--devices", type=int, help="local devices per process (default: all of them when "
                                                   "train.batch > 1, which must divide over them; one for batch 1)")
    group.add_argument("--coordinator", metavar="HOST:PORT", help="process 0's address, for several processes")
    group.add_argument("--num-processes", type=int, default=1, help="processes taking part (default: 1)")
    group.add_argument("--process-id", type=int, default=0, help="this process's number, 0 to N-1 (default: 0)")
    group.add_argument("--distributed", choices=("auto", "on", "off"), default="auto",
                       help="without --coordinator, let JAX read the processes from the cluster's environment: "
                            "auto (default) inside a SLURM srun step or an Open MPI job of several tasks, on "
                            "always (any cluster JAX detects), off never")


def config_from_arguments(args) -> ExperimentConfig:
    """The named configuration with the common command-line overrides applied."""
    config = get_config(args.config)
    if args.data:
        config = config.replace(data=args.data)
    if args.procedural:
        config = config.replace(data=None)
    if args.steps is not None:
        config = config.replace_train(steps=args.steps)
    if args.levels:
        config = config.replace(test_levels=tuple(args.levels))
    return override_all(config, args.set)


def distribution_from_arguments(args):
    """The :class:`jaxdenoise.training.distributed.Distribution` of ``--devices``, ``--coordinator``,
    ``--num-processes``, ``--process-id`` and ``--distributed``."""
    from jaxdenoise.training.distributed import Distribution

    # An explicit coordinator (or process count) says where the processes are; the default auto
    # then has nothing to detect.
    explicit = args.coordinator is not None or args.num_processes != 1
    cluster = "off" if explicit and args.distributed == "auto" else args.distributed
    return Distribution(devices=args.devices, coordinator=args.coordinator, num_processes=args.num_processes,
                        process_id=args.process_id, cluster=cluster)


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose refusals are one line on stderr and exit status 2, without the
    usage block, so a bad option reads as one plain sentence."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


def _check(ok: bool, message: str) -> None:
    if not ok:
        raise ValueError(message)


def validate(config: ExperimentConfig) -> ExperimentConfig:
    """``config`` unchanged if an experiment can run it, else a ValueError naming the first bad
    field and its allowed range. Cheap (no mesh is loaded), so programs call it before any work."""
    from jaxdenoise import baselines, noise

    train = config.train
    levels = ", ".join(noise.LEVELS)
    _check(isinstance(train.steps, int) and train.steps >= 1, f"steps must be a whole number >= 1, got {train.steps}")
    _check(train.patch_faces >= 100, f"patch_faces must be >= 100 faces, got {train.patch_faces}")
    _check(1 <= train.sampled_faces <= train.patch_faces,
           f"sampled_faces must lie in [1, patch_faces={train.patch_faces}], got {train.sampled_faces}")
    for name, chosen in (("test level", config.test_levels), ("training level", train.levels)):
        _check(len(chosen) >= 1, f"at least one {name} is needed; allowed: {levels}")
        for level in chosen:
            _check(level in noise.LEVELS, f"unknown {name} {level!r}; allowed: {levels}")
    for name in config.baselines or ():
        _check(name in baselines.BASELINES, f"unknown baseline {name!r}; allowed: {', '.join(baselines.BASELINES)}")
    _check(config.tune_grid in ("small", "full"), f"tune_grid must be 'small' or 'full', got {config.tune_grid!r}")
    _check(config.tune_meshes >= 1, f"tune_meshes must be >= 1, got {config.tune_meshes}")
    _check(config.vertex_iterations >= 0, f"vertex_iterations must be >= 0, got {config.vertex_iterations}")
    _check(config.inference_patch_faces >= 1_000,
           f"inference_patch_faces must be >= 1000 faces, got {config.inference_patch_faces}")
    _check(config.validation_meshes >= 0, f"validation_meshes must be >= 0, got {config.validation_meshes}")
    _check(isinstance(config.scan_views, int) and 0 <= config.scan_views <= 64,
           f"scan_views must be a whole number in [0, 64] (scans per training mesh), got {config.scan_views!r}")
    if config.data is None:
        _check(config.procedural_test >= 1, f"procedural_test must be >= 1 mesh, got {config.procedural_test}")
        _check(config.validation_meshes < config.procedural_train,
               f"procedural_train must exceed validation_meshes={config.validation_meshes} (at least one mesh to "
               f"train on), got {config.procedural_train}")
        for name in ("procedural_train_faces", "procedural_test_faces"):
            low, high = getattr(config, name)
            _check(100 <= low <= high, f"{name} must be (min, max) with 100 <= min <= max, got {(low, high)}")
    else:
        folder = Path(config.data)
        _check(folder.is_dir(), f"--data {config.data}: no such folder (a CNR-layout folder with train/ and test/)")
        for split in ("train", "test"):
            _check((folder / split).is_dir(), f"--data {config.data}: no {split}/ folder in it (CNR layout: train/ and test/)")
    return config


def experiment_config_from_dict(fields: dict) -> ExperimentConfig:
    """The :class:`ExperimentConfig` of a dict written by ``jaxdenoise.training.config_to_dict``
    (a work folder's ``config.json``): lists become the tuples the fields hold."""
    from jaxdenoise.training import config_from_dict

    fields = dict(fields)
    unknown = sorted(set(fields) - {f.name for f in dataclasses.fields(ExperimentConfig)})
    if unknown:
        raise ValueError(f"unknown experiment options: {', '.join(unknown)}")
    if "train" in fields:
        fields["train"] = config_from_dict(fields["train"])
    for name, value in fields.items():
        if isinstance(value, list):
            fields[name] = tuple(value)
    return ExperimentConfig(**fields)
