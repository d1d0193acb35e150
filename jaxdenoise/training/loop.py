"""The training loop: examples from the pool, a jitted step each, validation, checkpoints."""

from __future__ import annotations

import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from jaxdenoise.training.checkpoint import TrainState, init_state, initial_params, load_checkpoint, save_checkpoint
from jaxdenoise.training.config import TrainConfig, config_from_dict, config_to_dict
from jaxdenoise.training.examples import ExamplePool, ExampleSource, TrainingMesh, validation_examples
from jaxdenoise.training.losses import example_chamfer, example_error, loss_unit, make_optimizer, step_arguments, train_step_for


class Progress:
    """A one-line progress bar on a terminal; a line every ``log_every`` steps otherwise."""

    def __init__(self, total: int, start: int, log_every: int, stream=None, unit: str = "deg", factor: float = 1.0):
        self.total, self.start, self.log_every = total, start, log_every
        self.unit, self.factor = unit, factor
        self.stream = sys.stdout if stream is None else stream
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.t0 = time.perf_counter()

    def update(self, step: int, loss: float, validation: float | None = None) -> None:
        done = step - self.start
        elapsed = time.perf_counter() - self.t0
        rate = done / elapsed if elapsed > 0 else 0.0
        eta = (self.total - step) / rate if rate > 0 else float("nan")
        width = 24
        filled = int(width * step / max(self.total, 1))
        text = (
            f"[{'#' * filled}{'.' * (width - filled)}] step {step}/{self.total}"
            + f" loss {loss * self.factor:6.2f} {self.unit}"
            + (f" val {validation * self.factor:6.2f} {self.unit}" if validation is not None else "")
            + f" {rate:5.2f} step/s elapsed {_clock(elapsed)} left {_clock(eta)}"
        )
        if self.tty:
            self.stream.write("\r" + text + ("\n" if step >= self.total else ""))
            self.stream.flush()
        elif step % self.log_every == 0 or step >= self.total or validation is not None:
            print(text, file=self.stream, flush=True)


def _clock(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "--:--"
    seconds = int(seconds)
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}" if seconds >= 3600 else f"{seconds // 60:02d}:{seconds % 60:02d}"


@dataclass
class TrainResult:
    params: dict
    state: TrainState
    history: list
    compiled_signatures: int
    seconds: float


def train(
    config: TrainConfig,
    meshes: Sequence[TrainingMesh],
    validation: Sequence[TrainingMesh] = (),
    workdir: str | os.PathLike | None = None,
    resume: bool = True,
    stream=None,
) -> TrainResult:
    """Trains for ``config.steps`` steps (counting steps a resumed checkpoint already did).

    Args:
      config: the run.
      meshes: training meshes; ``validation``: held-back meshes, scored every
        ``config.validation_every`` steps and at the end (mean angle over all faces, degrees).
      workdir: where ``checkpoint.msgpack`` is written every ``checkpoint_every_s`` seconds and
        at the end; with ``resume``, a checkpoint there is continued exactly.
      stream: where progress goes (stdout by default).
    """
    stream = sys.stdout if stream is None else stream
    optimizer = make_optimizer(config)
    state = init_state(config, optimizer)
    checkpoint = Path(workdir) / "checkpoint.msgpack" if workdir is not None else None
    if checkpoint is not None and resume and checkpoint.is_file():
        state, saved = load_checkpoint(checkpoint, state)
        mine = config_to_dict(config)
        # A key that an older checkpoint lacks (at any depth) had its default value then.
        saved = config_to_dict(config_from_dict(saved, str(checkpoint)))
        # init_from only decides where a new run starts, so a resumed run may name another copy.
        differ = sorted(k for k in mine if k not in ("steps", "checkpoint_every_s", "log_every", "validation_every",
                                                     "init_from")
                        and saved[k] != mine[k])
        if differ:
            raise ValueError(f"{checkpoint} was written by a different configuration ({', '.join(differ)} differ)")
        print(f"resuming {checkpoint} at step {state.step}", file=stream, flush=True)
    elif config.init_from:
        state.params = initial_params(config.init_from, state.params)
        print(f"starting from the parameters of {config.init_from}", file=stream, flush=True)
    start_time = time.perf_counter()
    source = ExampleSource(meshes, config)
    pool = ExamplePool(source, config, state.step)
    held_back = validation_examples(validation, config) if validation else []
    step_fn = train_step_for(config)
    signatures = set()
    progress = Progress(config.steps, state.step, config.log_every, stream, *loss_unit(config))
    last_save = time.perf_counter()
    recent: list[float] = []

    def validate() -> float | None:
        if not held_back:
            return None
        if config.unregistered:
            return float(np.mean([example_chamfer(state.params, e, config) for e in held_back]))
        return float(np.mean([example_error(state.params, e, config.network) for e in held_back]))

    while state.step < config.steps:
        pool.advance(state.step)
        rng = state.rng
        example = pool.slots[int(rng.integers(config.pool_size))]
        signatures.add(example.signature)
        params, opt_state, loss = step_fn(state.params, state.opt_state, *step_arguments(example, config, rng))
        loss = float(loss)
        state.params, state.opt_state, state.step = params, opt_state, state.step + 1
        recent = (recent + [loss])[-config.log_every:]
        row = {"step": state.step, "loss": loss, "mesh": example.name, "level": example.level, "faces": example.n_faces}
        val = None
        if held_back and config.validation_every and state.step % config.validation_every == 0:
            val = row["validation"] = validate()
        state.history.append(row)
        progress.update(state.step, float(np.mean(recent)), val)
        if checkpoint is not None and time.perf_counter() - last_save >= config.checkpoint_every_s:
            save_checkpoint(checkpoint, state, config)
            last_save = time.perf_counter()
    if held_back and (not state.history or "validation" not in state.history[-1]):
        final = validate()
        if state.history:
            state.history[-1]["validation"] = final
        unit, factor = loss_unit(config)
        print(f"validation at step {state.step}: {final * factor:.2f} {unit}", file=stream, flush=True)
    if checkpoint is not None:
        save_checkpoint(checkpoint, state, config)
    return TrainResult(state.params, state, state.history, len(signatures), time.perf_counter() - start_time)
