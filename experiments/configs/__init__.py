"""Experiment configurations: ``test`` (seconds, for the test suite), ``default`` (the CPU-sized
run of ``python -m experiments.synthetic``, under 15 minutes on 2 cores) and ``paper`` (the
reference's training setting on the CNR training meshes)."""

from __future__ import annotations

import argparse
import dataclasses
import importlib
from dataclasses import dataclass

from jaxdenoise.train import TrainConfig

NAMES = ("test", "default", "paper", "shipped", "head_normal", "sharp", "assignment_paper", "assignment_spread", "assignment_ti", "normals_only", "local_frame", "bilateral_local", "he_init", "accumulate4", "he_cosine", "he_long", "unregistered_he", "unregistered_residual", "he_long2", "unregistered_smooth", "he_long3", "he_local_frame", "he_local_frame2", "he_long4", "he_long5", "he_blend", "he_blend2", "he_blend3", "he_blend4", "he_signs", "he_signs2", "he_signs3", "unregistered_short")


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

    def replace(self, **changes) -> "ExperimentConfig":
        return dataclasses.replace(self, **changes)

    def replace_train(self, **changes) -> "ExperimentConfig":
        return dataclasses.replace(self, train=self.train.replace(**changes))


def get_config(name: str) -> ExperimentConfig:
    """The configuration of ``experiments/configs/NAME.py``."""
    if name not in NAMES:
        raise ValueError(f"unknown configuration {name!r}; expected one of {', '.join(NAMES)}")
    return importlib.import_module(f"experiments.configs.{name}").get_config()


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


def add_common_arguments(parser, workdir: str) -> None:
    """The options every experiment program takes: configuration, data, work folder, overrides."""
    parser.add_argument("--config", choices=NAMES, default="default")
    parser.add_argument("--data", help="a CNR-layout folder (e.g. ../shared/meshes/synthetic); default: procedural")
    parser.add_argument("--procedural", action="store_true", help="procedural shapes even where the config names data")
    parser.add_argument("--workdir", default=workdir)
    parser.add_argument("--steps", type=int, help="override the number of training steps (of each network)")
    parser.add_argument("--levels", nargs="+", help="test noise levels (e.g. n2)")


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
    return config
