"""The diffusion agent's LightningModule: one module for every backend (``diffusion.backend``).

Training goes through :func:`genima.training.fit` (Trainer, DDP, atomic checkpoints, exact resume, loggers).
This module adds: the backend's denoising loss with the non-finite guard, AdamW with warm-up (paper
appendix), an optional EMA of the trained weights (kept in the Lightning checkpoint for exact resume; the EMA
weights are what inference uses), the diffusers ``save_pretrained`` folder written beside every checkpoint
(:meth:`save_artifacts`), checkpoints that hold only what trains (a ControlNet's weights, not the frozen
UNet, VAE and text encoders it steers, :meth:`trained_state_keys`), and at validation the held-out loss,
the target-accuracy metric (:mod:`genima.targets.accuracy`) and a PNG grid of held-out generations (also
logged to wandb).
"""

from __future__ import annotations

import contextlib
import io
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import lightning as L
import numpy as np
import torch
from diffusers.training_utils import EMAModel
from PIL import Image

from genima.config import to_dict
from genima.diffusion.agent import AGENT_FILE, to_uint8
from genima.diffusion.backends.base import DiffusionBackend
from genima.diffusion.config import TrainDiffusionConfig
from genima.diffusion.data import flatten_views
from genima.errors import GenimaError
from genima.fileio import write_bytes, write_json
from genima.targets.accuracy import TargetAccuracy, scalar_metrics
from genima.targets.detect import palette
from genima.targets.tiling import tile, untile
from genima.training import guard_loss, lr_schedule


def as_views(images: np.ndarray, frames: int) -> np.ndarray:
    """Generated images of ``frames`` frames -> (frames, V, s, s, 3): tiled images (frames, 2s, 2s, 3) are untiled
    with :func:`genima.targets.tiling.untile` (the one tiling code), single views (frames*V, s, s, 3) regrouped."""
    if len(images) == frames:
        return np.stack([untile(im) for im in images])
    return images.reshape(frames, -1, *images.shape[1:])


class DiffusionModule(L.LightningModule):
    def __init__(self, cfg: TrainDiffusionConfig, backend: DiffusionBackend, meta: dict[str, Any]):
        """``meta``: what inference needs besides weights (view_size, image_size, view_order, spheres, prompts,
        data); stored in ``genima_diffusion.json`` of every checkpoint folder."""
        super().__init__()
        self.cfg, self.backend, self.meta = cfg, backend, dict(meta)
        self.ema: EMAModel | None = None
        if cfg.optim.ema:
            self.ema = EMAModel(backend.trainable_parameters(), decay=cfg.optim.ema_decay)
        self.accuracy_colors = palette(meta["spheres"]) if meta.get("spheres") else None

    # --- optimisation ------------------------------------------------------------------------------------
    def configure_optimizers(self) -> Any:
        o = self.cfg.optim
        optimizer = torch.optim.AdamW(self.backend.trainable_parameters(), lr=o.lr, weight_decay=o.weight_decay,
                                      betas=tuple(o.betas))
        return lr_schedule(optimizer, o.lr_schedule, o.warmup_steps, self.cfg.trainer.max_steps)

    def training_step(self, batch: dict[str, Any], batch_idx: int) -> torch.Tensor | None:
        loss = guard_loss(self, self.backend.training_loss(flatten_views(batch)))
        if loss is not None:
            self.log("train/loss", loss, on_step=True, prog_bar=True, batch_size=len(batch["prompt"]))
        return loss

    def on_fit_start(self) -> None:
        if self.ema is not None:
            self.ema.to(self.device)

    def optimizer_step(self, epoch: int, batch_idx: int, optimizer: Any, optimizer_closure: Any = None) -> None:
        """The optimizer step, then the EMA's: once per optimizer step (gradient accumulation included), and
        before the checkpoint callbacks of the batch run, so a checkpoint holds the EMA of its own step."""
        super().optimizer_step(epoch, batch_idx, optimizer, optimizer_closure)
        if self.ema is not None:
            self.ema.step(self.backend.trainable_parameters())

    @contextlib.contextmanager
    def ema_weights(self) -> Iterator[None]:
        """Temporarily put the EMA weights into the backend (no-op without EMA)."""
        if self.ema is None:
            yield
            return
        params = self.backend.trainable_parameters()
        self.ema.store(params)
        self.ema.copy_to(params)
        try:
            yield
        finally:
            self.ema.restore(params)

    # --- checkpoints -------------------------------------------------------------------------------------
    def trained_state_keys(self) -> tuple[list[str], dict[str, str]]:
        """The state-dict keys of what trains (the trainable parameters and the buffers of the trainable
        modules), each tensor under its first name, and the other names some of them also go by
        (instruct-pix2pix's UNet is both ``backend.trainable`` and ``backend.unet``)."""
        trained = {id(t) for t in self.backend.trainable_parameters()}
        trained |= {id(t) for m in self.backend.trainable_modules() for t in m.buffers()}
        first: dict[int, str] = {}
        aliases: dict[str, str] = {}
        for name, tensor in self.state_dict(keep_vars=True).items():
            if id(tensor) not in trained:
                continue
            if id(tensor) in first:
                aliases[name] = first[id(tensor)]
            else:
                first[id(tensor)] = name
        return list(first.values()), aliases

    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        """Keep only what trains: the frozen base (UNet, VAE, text encoders of the ControlNet backends; the
        base UNet under LoRA) is the base model the run loads from ``diffusion.model_id``, not training state."""
        keys, _ = self.trained_state_keys()
        checkpoint["state_dict"] = {k: checkpoint["state_dict"][k] for k in keys}
        if self.ema is not None:
            checkpoint["ema"] = self.ema.state_dict()
        checkpoint["genima_diffusion"] = self.meta_dict()

    def on_load_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        """Complete the saved trained weights with the frozen base loaded at start-up, so that Lightning's
        strict loading still checks every trained weight (a checkpoint of an older genima holds all of them)."""
        state = checkpoint["state_dict"]
        keys, aliases = self.trained_state_keys()
        missing = [k for k in keys if k not in state]
        if missing:
            raise GenimaError(f"the checkpoint lacks trained weights {missing[:3]} (of {len(missing)}): it was "
                              "written for another diffusion.backend or model")
        for alias, name in aliases.items():
            state.setdefault(alias, state[name])
        for name, tensor in self.state_dict().items():
            state.setdefault(name, tensor)
        if self.ema is not None and "ema" in checkpoint:
            self.ema.load_state_dict(checkpoint["ema"])

    def meta_dict(self) -> dict[str, Any]:
        return {**self.meta, "config": to_dict(self.cfg.diffusion), "step": int(self.global_step)}

    def save_artifacts(self, directory: Path) -> None:
        """Called by :func:`genima.training.fit` beside each checkpoint (atomically): diffusers folders."""
        with self.ema_weights():
            self.backend.save_pretrained(Path(directory))
        write_json(Path(directory) / AGENT_FILE, self.meta_dict())

    # --- validation --------------------------------------------------------------------------------------
    def on_validation_epoch_start(self) -> None:
        self._accuracy = TargetAccuracy(self.accuracy_colors, self.meta["spheres"]["links"]) \
            if self.accuracy_colors is not None and self.cfg.diffusion.target == "spheres" else None
        self._grid: list[np.ndarray] = []

    def validation_step(self, batch: dict[str, Any], batch_idx: int) -> None:
        n = len(batch["prompt"])
        seed = self.cfg.validation.seed + batch_idx
        flat = flatten_views(batch)
        with torch.random.fork_rng(devices=[self.device] if self.device.type == "cuda" else []):
            torch.manual_seed(seed)
            loss = self.backend.training_loss(flat)
        self.log("val/loss", loss, on_epoch=True, sync_dist=True, batch_size=n)
        generator = torch.Generator(self.device).manual_seed(seed)
        with self.ema_weights():
            generated = self.backend.sample(flat["observation"], flat["prompt"], self.cfg.diffusion.steps, generator)
        gv, tv, ov = (as_views(to_uint8(x), n) for x in (generated, flat["target"], flat["observation"]))
        if self._accuracy is not None:
            for i in range(n):
                self._accuracy.add(gv[i], tv[i], ov[i], batch["sphere_uv"][i].cpu().numpy(),
                                   batch["sphere_visible"][i].cpu().numpy(), int(batch["target_gripper_open"][i]))
        for i in range(n):
            if len(self._grid) < self.cfg.validation.images:
                self._grid.append(np.concatenate([tile(ov[i]), tile(gv[i]), tile(tv[i])], axis=1))

    def on_validation_epoch_end(self) -> None:
        accuracy = self._accuracy
        if accuracy is not None and self.trainer.world_size > 1 and torch.distributed.is_initialized():
            # Each rank scored its shard of the held-out frames: pool the counts so every rank logs the same.
            states: list[Any] = [None] * self.trainer.world_size
            torch.distributed.all_gather_object(states, accuracy.state())
            accuracy = TargetAccuracy(accuracy.colors, accuracy.links)
            for state in states:
                accuracy.merge(state)
        if accuracy is not None and accuracy.frames:
            for k, v in scalar_metrics(accuracy.summary()).items():
                self.log(k, v)
        if self._grid and self.trainer.is_global_zero:
            grid = np.concatenate(self._grid, axis=0)  # rows: observation | generated | ground truth
            buf = io.BytesIO()
            Image.fromarray(grid).save(buf, format="PNG")
            out = Path(self.trainer.default_root_dir) / "val_images" / f"step-{self.global_step:06d}.png"
            write_bytes(out, buf.getvalue())
            for logger in self.loggers:
                if hasattr(logger, "log_image"):
                    logger.log_image(key="val/images", images=[grid], step=self.global_step,
                                     caption=["observation | generated | ground truth"])
