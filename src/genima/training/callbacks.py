"""Callbacks used by every training stage: exact-resume RNG state, non-finite loss guard, metrics JSON, CPU time
per checkpoint, and progress lines when there is no terminal."""

from __future__ import annotations

import math
import random
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from lightning.pytorch import Callback, LightningModule, Trainer

from genima.errors import GenimaError
from genima.fileio import write_json


class NonFiniteLossError(GenimaError):
    pass


def guard_loss(module: LightningModule, loss: torch.Tensor) -> torch.Tensor | None:
    """Return ``loss``, or ``None`` when it is not finite: Lightning then skips that optimizer step.

    Skipped steps are counted (``train/nonfinite_skipped``); after ``max_nonfinite_in_a_row`` in a row
    training stops with a clear message (set by :func:`genima.training.fit`, default 20).
    """
    state = module.__dict__.setdefault("_nonfinite", {"in_a_row": 0, "total": 0})
    if torch.isfinite(loss).all():
        state["in_a_row"] = 0
        return loss
    state["in_a_row"] += 1
    state["total"] += 1
    module.log("train/nonfinite_skipped", float(state["total"]), on_step=True, prog_bar=False)
    limit = getattr(module, "max_nonfinite_in_a_row", 20)
    if state["in_a_row"] >= limit:
        step = module.trainer.global_step if module._trainer is not None else -1
        raise NonFiniteLossError(
            f"training stopped at step {step}: {state['in_a_row']} non-finite losses in a row "
            "(lower the learning rate, check the data, or use another precision)"
        )
    return None


def rng_state() -> dict[str, Any]:
    """Python, numpy and torch (CPU, and CUDA once initialised) RNG states as tensors and plain values, so a
    checkpoint holding them loads with ``weights_only=True``."""
    state: dict[str, Any] = {"python": random.getstate(), "numpy": _numpy_state(np.random.get_state()),
                             "torch": torch.get_rng_state()}
    if torch.cuda.is_available() and torch.cuda.is_initialized():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def _numpy_state(state: tuple[Any, ...] | dict[str, Any]) -> dict[str, Any]:
    """numpy's legacy state tuple (an ndarray inside) as a tensor and plain values; a converted one as is."""
    if isinstance(state, dict):
        return state
    _, key, pos, has_gauss, gauss = state
    return {"key": torch.from_numpy(np.asarray(key).astype(np.int64)), "pos": int(pos), "has_gauss": int(has_gauss),
            "gauss": float(gauss)}


def safe_rng_state(state: dict[str, Any]) -> dict[str, Any]:
    """An RNG state an older genima stored (numpy's state as an ndarray) in :func:`rng_state`'s form."""
    return {**state, "numpy": _numpy_state(state["numpy"])}


def set_rng_state(state: dict[str, Any]) -> None:
    """Restore what :func:`rng_state` returned (or what an older genima stored)."""
    random.setstate(state["python"])
    n = _numpy_state(state["numpy"])
    np.random.set_state(("MT19937", np.asarray(n["key"], dtype=np.int64).astype(np.uint32), n["pos"], n["has_gauss"],
                         n["gauss"]))
    torch.set_rng_state(state["torch"])
    cuda = state.get("cuda")
    if cuda is not None and torch.cuda.is_available() and len(cuda) == torch.cuda.device_count():
        torch.cuda.set_rng_state_all(cuda)


class RNGStateCallback(Callback):
    """Saves Python/numpy/torch RNG states in each checkpoint and restores them right before the first
    training batch after a resume, so a resumed run draws the same dropout masks and noise.

    Validation runs between the RNG states of two training steps: it may draw random numbers (a Diffusion
    Policy loss does), so the states are put back when it ends. Training then draws the same numbers whether
    or not, and wherever, validation ran, and a checkpoint saved just before a validation resumes exactly.
    (Data augmentation does not use these states: each sample is seeded by its position in the sample
    stream, :class:`genima.training.sampling.Draw`.)
    """

    def __init__(self) -> None:
        self._pending: dict[str, Any] | None = None
        self._before_validation: dict[str, Any] | None = None

    def state_dict(self) -> dict[str, Any]:
        return rng_state()

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        self._pending = state_dict

    def on_train_batch_start(self, trainer: Trainer, pl_module: LightningModule, batch: Any, batch_idx: int) -> None:
        if self._pending is not None:
            set_rng_state(self._pending)
            self._pending = None

    def on_validation_start(self, trainer: Trainer, pl_module: LightningModule) -> None:
        if trainer.state.fn == "fit":
            self._before_validation = rng_state()

    def on_validation_end(self, trainer: Trainer, pl_module: LightningModule) -> None:
        if self._before_validation is not None:
            set_rng_state(self._before_validation)
            self._before_validation = None


class MetricsJSONCallback(Callback):
    """Writes the last logged scalar metrics to ``out_dir/metrics.json`` (what ``dvc metrics`` reads)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)

    def _write(self, trainer: Trainer) -> None:
        if not trainer.is_global_zero:
            return
        metrics: dict[str, Any] = {"step": int(trainer.global_step)}
        for k, v in trainer.callback_metrics.items():
            f = float(v)
            metrics[k] = f if math.isfinite(f) else None
        write_json(self.path, metrics)

    def on_validation_end(self, trainer: Trainer, pl_module: LightningModule) -> None:
        if not trainer.sanity_checking:
            self._write(trainer)

    def on_train_end(self, trainer: Trainer, pl_module: LightningModule) -> None:
        self._write(trainer)


class CPUTimeCallback(Callback):
    """The training process's CPU time (user + system over all its threads, :func:`time.process_time`, start-up
    included) summed over every sitting of a resumed run, written at each saved step to ``path`` as
    ``{"step": CPU minutes}``: the compute axis of the scaling measurements (docs/results.md). Carried across a
    resume in the checkpoint. Data-loader worker processes are not counted (the CPU stages use none)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self._before = 0.0  # CPU seconds of earlier sittings, up to the checkpoint this one resumed from

    def cpu_minutes(self) -> float:
        return (self._before + time.process_time()) / 60.0

    def state_dict(self) -> dict[str, Any]:
        return {"cpu_seconds": self.cpu_minutes() * 60.0}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        self._before = float(state_dict["cpu_seconds"])

    def on_save_checkpoint(self, trainer: Trainer, pl_module: LightningModule, checkpoint: dict[str, Any]) -> None:
        if not trainer.is_global_zero:
            return
        import json

        steps = json.loads(self.path.read_text()) if self.path.is_file() else {}
        steps = {k: v for k, v in steps.items() if int(k) < trainer.global_step}  # a rerun overwrites later steps
        steps[str(trainer.global_step)] = round(self.cpu_minutes(), 3)
        write_json(self.path, steps)


class ProgressLines(Callback):
    """A plain log line every ``interval`` seconds (step, loss, steps/s) for runs without a terminal (CI, SLURM,
    nohup), where Lightning's progress bar is off."""

    def __init__(self, stage: str, interval: float):
        self.stage, self.interval = stage, interval
        self._last = self._start = 0.0
        self._first_step = 0

    def on_train_start(self, trainer: Trainer, pl_module: LightningModule) -> None:
        self._last = self._start = time.monotonic()
        self._first_step = trainer.global_step

    def on_train_batch_end(self, trainer: Trainer, pl_module: LightningModule, outputs: Any, batch: Any,
                           batch_idx: int) -> None:
        now = time.monotonic()
        if now - self._last < self.interval or not trainer.is_global_zero:
            return
        self._last = now
        from genima.log import get_logger

        loss = trainer.callback_metrics.get("train/loss")
        rate = (trainer.global_step - self._first_step) / max(now - self._start, 1e-9)
        get_logger("genima.train").info(
            f"{self.stage}: step {trainer.global_step}/{trainer.max_steps}"
            + (f", train/loss {float(loss):.4g}" if loss is not None else "") + f" ({rate:.2f} steps/s)")
