"""The training loop: examples from the pool, a jitted step each, validation, checkpoints."""

from __future__ import annotations

import io
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from jaxdenoise.training import batch as batches
from jaxdenoise.training import cascade, distributed
from jaxdenoise.training.checkpoint import TrainState, init_state, load_checkpoint, save_checkpoint
from jaxdenoise.training.graft import initial_params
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
    distribution: distributed.Distribution | None = None,
    meshes_shared: bool = False,
    on_validation: Callable[[int, dict], None] | None = None,
) -> TrainResult:
    """Trains for ``config.steps`` steps (counting steps a resumed checkpoint already did).

    Args:
      config: the run.
      meshes: training meshes; ``validation``: held-back meshes, scored every
        ``config.validation_every`` steps and at the end (mean angle over all faces, degrees).
      workdir: where ``checkpoint.msgpack`` is written every ``checkpoint_every_s`` seconds and
        at the end; with ``resume``, a checkpoint there is continued exactly.
      stream: where progress goes (stdout by default).
      distribution: devices and processes (:class:`jaxdenoise.training.distributed.Distribution`,
        after :func:`~jaxdenoise.training.distributed.initialize`). With ``config.batch`` 1 on one
        device the single-example step runs, as it always has; otherwise each step's batch is
        split over the devices of every process. Each process trains on its share of ``meshes``
        (:func:`~jaxdenoise.training.distributed.share`); process 0 alone validates, logs and
        writes checkpoints, and every process resumes from the work folder's checkpoint (a shared
        filesystem), on any number of processes.
      meshes_shared: ``meshes`` are already this process's share (a program that loads only its
        share, as ``experiments.synthetic`` does), to train on as they are.
      on_validation: called as ``on_validation(step, params)`` after each validation, the one at
        the end included, for scores of the parameters at those steps beside the validation's.
    """
    distribution = distributed.Distribution() if distribution is None else distribution
    if config.cascade_from is not None:
        cascade.check_stage(config.cascade_from)
    local_devices = distributed.local_devices_used(distribution, config)
    batched = config.batch > 1 or local_devices > 1 or jax.process_count() > 1
    distributed.check_same_run(config, {"devices_per_process": local_devices})
    writer = distributed.is_writer()
    stream = (sys.stdout if stream is None else stream) if writer else io.StringIO()
    optimizer = make_optimizer(config)
    parallel = distributed.DataParallel(config, optimizer, local_devices) if batched else None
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
    if parallel is None:
        source = ExampleSource(meshes, config)
        step_fn = train_step_for(config)
    else:
        source = _process_source(meshes, config, parallel, meshes_shared)
        distributed.check_same_step(state.step)
        state.params, state.opt_state = parallel.replicate(state.params), parallel.replicate(state.opt_state)
    pool = ExamplePool(source, config, state.step)
    held_back = validation_examples(validation, config) if validation and writer else []
    signatures = set()
    progress = Progress(config.steps, state.step, config.log_every, stream, *loss_unit(config))
    last_save = time.perf_counter()
    recent: list[float] = []

    def snapshot() -> TrainState:
        """The state with host copies of replicated arrays (this process's own, no collective)."""
        if parallel is None:
            return state
        return TrainState(distributed.host(state.params), distributed.host(state.opt_state), state.step, state.rng,
                          state.history)

    def validate() -> float | None:
        if not held_back:
            return None
        params = snapshot().params
        if config.unregistered:
            return float(np.mean([example_chamfer(params, e, config) for e in held_back]))
        return float(np.mean([example_error(params, e, config.network) for e in held_back]))

    while state.step < config.steps:
        pool.advance(state.step)
        if parallel is not None:
            state.params, state.opt_state, loss, row, signature = _batched_step(state, pool, config, parallel)
            signatures.add(signature)
            state.step += 1
        else:
            rng = state.rng
            example = pool.slots[int(rng.integers(config.pool_size))]
            signatures.add(example.signature)
            params, opt_state, loss = step_fn(state.params, state.opt_state, *step_arguments(example, config, rng))
            loss = float(loss)
            state.params, state.opt_state, state.step = params, opt_state, state.step + 1
            row = {"step": state.step, "loss": loss, "mesh": example.name, "level": example.level,
                   "faces": example.n_faces}
        recent = (recent + [loss])[-config.log_every:]
        val = None
        if held_back and config.validation_every and state.step % config.validation_every == 0:
            val = row["validation"] = validate()
            if on_validation is not None:
                on_validation(state.step, snapshot().params)
        state.history.append(row)
        progress.update(state.step, float(np.mean(recent)), val)
        if writer and checkpoint is not None and time.perf_counter() - last_save >= config.checkpoint_every_s:
            save_checkpoint(checkpoint, snapshot(), config)
            last_save = time.perf_counter()
    if held_back and (not state.history or "validation" not in state.history[-1]):
        final = validate()
        if state.history:
            state.history[-1]["validation"] = final
        unit, factor = loss_unit(config)
        print(f"validation at step {state.step}: {final * factor:.2f} {unit}", file=stream, flush=True)
        if on_validation is not None:
            on_validation(state.step, snapshot().params)
    if writer and checkpoint is not None:
        save_checkpoint(checkpoint, snapshot(), config)
    if parallel is not None:
        final_state = snapshot()
        state = TrainState(jax.tree_util.tree_map(jnp.asarray, final_state.params),
                           jax.tree_util.tree_map(jnp.asarray, final_state.opt_state), state.step, state.rng,
                           state.history)
    return TrainResult(state.params, state, state.history, len(signatures), time.perf_counter() - start_time)


def _process_source(meshes: Sequence[TrainingMesh], config: TrainConfig,
                    parallel: distributed.DataParallel, shared: bool = False) -> ExampleSource:
    """This process's examples: its share of the meshes (``shared``: ``meshes`` are it), and for
    processes after the first an example seed of their own, so that no two processes draw the
    same noise and patches."""
    process, processes = jax.process_index(), jax.process_count()
    mine = list(meshes) if shared else distributed.share(meshes, process, processes)
    if not mine:
        raise ValueError(f"{len(meshes)} training meshes cannot give each of {processes} processes one"
                         if not shared else f"process {process} of {processes} has no training mesh")
    local_batch = parallel.local_groups * parallel.patches_per_group
    if local_batch > config.pool_size:
        raise ValueError(f"pool_size {config.pool_size} is below the {local_batch} patches each process draws per "
                         f"step: raise pool_size to at least {local_batch}")
    if process > 0:
        seed = int(np.random.SeedSequence([config.steps_seed, 19, process]).generate_state(1)[0] >> 1)
        config = config.replace(example_seed=seed)
    return ExampleSource(mine, config)


def _batched_step(state: TrainState, pool: ExamplePool, config: TrainConfig, parallel: distributed.DataParallel):
    """One step over this process's groups: ``(params, opt_state, loss, history row, signature)``.

    Its randomness comes from ``(steps_seed, step, process)`` alone: which pool slots, then for
    each patch in turn a rotation and the loss rows. So a batch split over more devices draws
    the same patches, rotations and rows, and a resumed run continues exactly."""
    rng = np.random.default_rng([config.steps_seed, 17, state.step, jax.process_index()])
    per_group = parallel.patches_per_group
    chosen = rng.choice(config.pool_size, size=parallel.local_groups * per_group, replace=False)
    examples = [pool.slots[int(i)] for i in chosen]
    hierarchies = [batches.host_hierarchy(e) for e in examples]
    parts = [slice(g * per_group, (g + 1) * per_group) for g in range(parallel.local_groups)]
    real = np.max([batches.real_sizes(hierarchies[part]) for part in parts], axis=0)
    sizes = batches.padded_sizes(distributed.step_sizes(real))
    # The Chamfer arrays of every patch of the step share one padding too, agreed the same way.
    chamfer_sizes = distributed.step_sizes(batches.unregistered_sizes(examples)) if config.unregistered else None
    groups = batches.stack([batches.make_group(examples[part], config, rng, sizes, hierarchies[part], chamfer_sizes)
                            for part in parts])
    params, opt_state, loss = parallel.step(state.params, state.opt_state, parallel.put(groups))
    loss = float(distributed.host(loss))
    row = {"step": state.step + 1, "loss": loss, "mesh": "+".join(e.name for e in examples),
           "level": "+".join(e.level for e in examples), "faces": sum(e.n_faces for e in examples)}
    return params, opt_state, loss, row, batches.signature(groups)
