"""One training entry point for both stages: ``fit(build_module, train_set, val_set, trainer_cfg, out_dir, ...)``.

It seeds, then builds the module (so its initial weights follow ``trainer.seed``), builds data loaders with a
step-indexed sampler (exact resume, DDP-sharded), the Lightning Trainer from :class:`TrainerConfig` (devices,
nodes, strategy, precision), loggers, atomic checkpoints and RNG-state callbacks, resumes from the newest
intact checkpoint in ``out_dir/checkpoints`` (read with ``weights_only=True``), and writes ``config.yaml``,
``metrics.json``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import lightning as L
import torch
from torch.utils.data import DataLoader, Dataset

from genima.fileio import read_json, write_text
from genima.identity import CODE_KEY, DATA_IDENTITY_KEY, check_same_run, flatten
from genima.log import get_logger, progress_interval, progress_mode
from genima.training.callbacks import CPUTimeCallback, MetricsJSONCallback, ProgressLines, RNGStateCallback
from genima.training.checkpoint_files import remove_leftovers, require_safe
from genima.training.checkpointing import ArtifactCheckpoint, AtomicCheckpointIO, checkpoint_dir, last_checkpoint
from genima.training.config import TrainerConfig
from genima.training.sampling import StepSampler
from genima.training.schedule import follows_length
from genima.training.tracking import RUN_INFO, build_loggers, finish_runs, merge_csv_logs, stage_code

log = get_logger(__name__)


@dataclass
class FitResult:
    out_dir: Path
    global_step: int
    last_checkpoint: Path | None
    metrics: dict[str, float] = field(default_factory=dict)


def _devices(spec: str) -> int | str | list[int]:
    spec = str(spec).strip()
    if spec == "auto" or spec == "-1":
        return spec if spec == "auto" else -1
    if "," in spec:
        return [int(x) for x in spec.split(",") if x]
    return int(spec)


class StepDataModule(L.LightningDataModule):
    """Creates loaders inside the (possibly DDP) process, once rank and world size are known."""

    def __init__(self, train_set: Dataset, val_set: Dataset | None, cfg: TrainerConfig, collate_fn: Any = None):
        super().__init__()
        self.train_set, self.val_set, self.cfg, self.collate_fn = train_set, val_set, cfg, collate_fn

    def _loader(self, dataset: Dataset, sampler: Any, seed: int) -> DataLoader:
        cfg = self.cfg
        return DataLoader(dataset, batch_size=cfg.batch_size, sampler=sampler, num_workers=cfg.num_workers,
                          collate_fn=self.collate_fn, persistent_workers=cfg.num_workers > 0,
                          worker_init_fn=_worker_init, generator=torch.Generator().manual_seed(seed),
                          drop_last=False)

    def train_dataloader(self) -> DataLoader:
        trainer = self.trainer
        sampler = StepSampler(len(self.train_set), seed=self.cfg.seed,
                              samples_per_step=self.cfg.batch_size * self.cfg.accumulate_grad_batches,
                              start_step=lambda: trainer.global_step,
                              rank=trainer.global_rank, world_size=trainer.world_size)
        return self._loader(self.train_set, sampler, self.cfg.seed)

    def val_dataloader(self) -> DataLoader | list:
        if self.val_set is None or len(self.val_set) == 0:
            return []
        trainer = self.trainer
        indices = list(range(trainer.global_rank, len(self.val_set), trainer.world_size))
        return self._loader(self.val_set, indices, self.cfg.seed + 1)


def _worker_init(worker_id: int) -> None:
    from genima.seeding import limit_threads

    limit_threads(1)


def build_trainer(cfg: TrainerConfig, out_dir: Path, stage: str, run_config: dict[str, Any],
                  has_val: bool, extra_callbacks: list[Any] | None = None) -> L.Trainer:
    ckpt = ArtifactCheckpoint(dirpath=str(checkpoint_dir(out_dir)), filename="step-{step:06d}",
                              auto_insert_metric_name=False, every_n_train_steps=cfg.checkpoint_every_n_steps,
                              save_top_k=-1, save_last=False, save_on_train_epoch_end=False,
                              keep_last=cfg.keep_last_checkpoints, enable_version_counter=False)
    callbacks = [ckpt, RNGStateCallback(), MetricsJSONCallback(out_dir / "metrics.json"),
                 CPUTimeCallback(out_dir / "cpu_time.json"), *(extra_callbacks or [])]
    mode = progress_mode()
    show_progress = mode == "bar"
    if mode == "lines":
        callbacks.append(ProgressLines(stage, progress_interval()))
    return L.Trainer(
        accelerator=cfg.accelerator, devices=_devices(cfg.devices), num_nodes=cfg.num_nodes, strategy=cfg.strategy,
        precision=cfg.precision, max_steps=cfg.max_steps, max_epochs=-1,
        accumulate_grad_batches=cfg.accumulate_grad_batches,
        gradient_clip_val=cfg.gradient_clip_val or None,
        val_check_interval=min(cfg.val_every_n_steps * cfg.accumulate_grad_batches,
                               cfg.max_steps * cfg.accumulate_grad_batches) if has_val else None,
        check_val_every_n_epoch=None if has_val else 1,
        limit_val_batches=None if has_val else 0,
        num_sanity_val_steps=0, log_every_n_steps=cfg.log_every_n_steps,
        logger=build_loggers(cfg.tracking, out_dir, stage, run_config) or False,
        callbacks=callbacks, plugins=[AtomicCheckpointIO(trust=cfg.trust_checkpoint)],
        enable_progress_bar=show_progress,
        enable_model_summary=False, use_distributed_sampler=False, default_root_dir=str(out_dir),
        deterministic=False,
    )


#: Keys a resume may change: where and how fast the run goes, how often it saves and logs; not what it learns.
#: ``trainer.max_steps`` only under a schedule that ignores it (:func:`resumable_changes`).
RESUMABLE_CHANGES = ("trainer.max_steps", "trainer.resume", "trainer.tracking", "trainer.num_workers",
                     "trainer.devices", "trainer.num_nodes", "trainer.strategy", "trainer.accelerator",
                     "trainer.cpu_threads", "trainer.checkpoint_every_n_steps", "trainer.keep_last_checkpoints",
                     "trainer.log_every_n_steps", "trainer.max_nonfinite_in_a_row", "out_dir")


def resumable_changes(run_config: dict[str, Any]) -> tuple[str, ...]:
    """:data:`RESUMABLE_CHANGES` of ``run_config``'s run: without ``trainer.max_steps`` when one of its
    learning-rate schedules (a key ``lr_schedule``) follows the run's length, as cosine decay does. A longer run
    then has another rate at every step after the warm-up, so it starts afresh instead of continuing the shorter
    run with a stretched decay (docs/decisions.md, "What may change on resume")."""
    schedules = [v for k, v in flatten(run_config).items() if k.rpartition(".")[2] == "lr_schedule"]
    if any(follows_length(s) for s in schedules):
        return tuple(k for k in RESUMABLE_CHANGES if k != "trainer.max_steps")
    return RESUMABLE_CHANGES


def _resume_checkpoint(out_dir: Path, run_config: dict[str, Any], stage: str,
                       defaults: dict[str, Any] | None = None) -> Path | None:
    """``last.ckpt`` when it was trained with the same config (:mod:`genima.identity`, a resume may change
    :func:`resumable_changes`); otherwise the stale checkpoints are moved aside (``checkpoints.stale-N``) so
    that a changed experiment (e.g. under ``dvc exp run``) starts fresh."""
    from omegaconf import OmegaConf

    last = last_checkpoint(out_dir)
    if last is None:
        return None
    saved_path = out_dir / "config.yaml"
    saved: dict[str, Any] = OmegaConf.to_container(OmegaConf.load(saved_path)) if saved_path.is_file() else {}  # type: ignore[assignment]
    code = stage_code(stage)
    if code is not None:  # the code's digest is kept beside the config, in run_info.json
        info_path = out_dir / RUN_INFO
        recorded = read_json(info_path).get(CODE_KEY) if info_path.is_file() else None
        saved, run_config = {**saved, **({CODE_KEY: recorded} if recorded else {})}, {**run_config, CODE_KEY: code}
    same = check_same_run(checkpoint_dir(out_dir), saved, run_config, f"{stage} checkpoints",
                          free=resumable_changes(run_config), defaults=defaults, policy="keep")
    return last if same else None


#: Settings of how one invocation may read files, not of what the run learns: left out of the recorded config
#: (``config.yaml``, the trackers), so granting trust to an old checkpoint never counts as a changed experiment.
INVOCATION_KEYS = ("trust_checkpoint",)


def recorded_config(run_config: dict[str, Any]) -> dict[str, Any]:
    """``run_config`` without :data:`INVOCATION_KEYS` in its ``trainer`` section."""
    trainer = run_config.get("trainer")
    if not isinstance(trainer, dict):
        return run_config
    return {**run_config, "trainer": {k: v for k, v in trainer.items() if k not in INVOCATION_KEYS}}


def fit(module: L.LightningModule | Callable[[], L.LightningModule], train_set: Dataset, val_set: Dataset | None,
        cfg: TrainerConfig, out_dir: str | Path, stage: str, run_config: dict[str, Any], collate_fn: Any = None,
        extra_callbacks: list[Any] | None = None, run_defaults: dict[str, Any] | None = None,
        data_identity: str | None = None) -> FitResult:
    """Train for ``cfg.max_steps`` optimizer steps, resuming from ``out_dir`` when possible.

    ``module``: a function that builds the LightningModule, called after seeding so that two runs with the same
    ``trainer.seed`` start from the same weights; or a module whose weights are set already. ``run_defaults``:
    the defaults of ``run_config``'s schema, see :func:`genima.identity.changes`. ``data_identity``: the training
    data's (:meth:`genima.data.store.EpisodeStore.identity`), recorded with ``run_config`` so that a run on other
    data at the same path starts afresh instead of resuming (None: data without one, as a test's tensors).
    """
    from lightning.pytorch.utilities import rank_zero_only
    from omegaconf import OmegaConf

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if rank_zero_only.rank == 0:  # other ranks start while rank 0 waits for them, before anything is saved
        remove_leftovers(out_dir)
    L.seed_everything(cfg.seed, workers=True, verbose=False)
    if cfg.cpu_threads:
        torch.set_num_threads(cfg.cpu_threads)
    if not isinstance(module, L.LightningModule):
        module = module()
    run_config = recorded_config(run_config if data_identity is None
                                 else {**run_config, DATA_IDENTITY_KEY: data_identity})
    run_defaults = recorded_config(run_defaults) if run_defaults is not None else None
    resume = _resume_checkpoint(out_dir, run_config, stage, run_defaults) if cfg.resume else None
    if resume is not None:
        require_safe(resume, cfg.trust_checkpoint)
    write_text(out_dir / "config.yaml", OmegaConf.to_yaml(OmegaConf.create(run_config)))
    module.max_nonfinite_in_a_row = cfg.max_nonfinite_in_a_row
    data = StepDataModule(train_set, val_set, cfg, collate_fn)
    has_val = val_set is not None and len(val_set) > 0
    trainer = build_trainer(cfg, out_dir, stage, run_config, has_val, extra_callbacks)
    if resume is not None:
        log.info(f"{stage}: resuming from {resume}")
    try:
        trainer.fit(module, datamodule=data, ckpt_path=str(resume) if resume else None)
    finally:
        finish_runs(trainer.loggers)
        if rank_zero_only.rank == 0:
            merge_csv_logs(out_dir)
    metrics = {k: float(v) for k, v in trainer.callback_metrics.items()}
    return FitResult(out_dir, int(trainer.global_step), last_checkpoint(out_dir), metrics)
