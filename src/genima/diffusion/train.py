"""``genima train diffusion data=OUT_OF_RENDER out_dir=DIR [overrides]``."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from genima.config import to_dict
from genima.constants import VIEW_ORDER
from genima.diffusion.backends import build_backend
from genima.diffusion.config import TrainDiffusionConfig, resolve_defaults
from genima.diffusion.data import (
    DiffusionPairs,
    check_views,
    moving_frames,
    open_pairs,
    prompts_of,
    split_keys,
    spread_frames,
)
from genima.diffusion.module import DiffusionModule
from genima.log import get_logger
from genima.training import fit

log = get_logger(__name__)


def build(cfg: TrainDiffusionConfig) -> tuple[Callable[[], DiffusionModule], DiffusionPairs, DiffusionPairs | None]:
    """A function that builds the module (:func:`genima.training.fit` calls it after seeding, so the initial
    weights follow ``trainer.seed``) and the train / held-out datasets of a config (defaults resolved in
    place)."""
    resolve_defaults(cfg)
    store = open_pairs(cfg.data, cfg.diffusion.target)
    check_views(store)
    train_keys, held_keys = split_keys(store, cfg.validation.episodes_per_task)
    still = cfg.still_frames
    frames = moving_frames(store, train_keys, still.max_changed_pixels) if still.drop else None
    train_set = DiffusionPairs(store, train_keys, cfg.augment.color_jitter, cfg.augment.crop_padding, frames)
    val_set = None
    if held_keys:
        held = DiffusionPairs(store, held_keys)
        val_set = DiffusionPairs(store, held_keys, frames=spread_frames(held, cfg.validation.max_frames))
    prompts = prompts_of(store, store.keys())
    meta = {
        "backend": cfg.diffusion.backend, "target": cfg.diffusion.target, "view_size": train_set.view_size,
        "image_size": train_set.size, "tiled": train_set.tiled, "view_order": list(VIEW_ORDER), "prompts": prompts,
        "spheres": store.info.extra.get("spheres"), "K": store.info.extra.get("K"), "data": str(store.root),
        "held_out_episodes": [str(k) for k in held_keys],
    }

    def build_module() -> DiffusionModule:
        module = DiffusionModule(cfg, build_backend(cfg.diffusion, train_set.size, prompts, cfg.out_dir), meta)
        trained = sum(p.numel() for p in module.backend.trainable_parameters())
        log.info(f"train diffusion: {trained / 1e6:.2f} M trained parameters")
        return module

    return build_module, train_set, val_set


def run(cfg: TrainDiffusionConfig) -> int:
    build_module, train_set, val_set = build(cfg)
    log.info(f"train diffusion: backend {cfg.diffusion.backend}, target {cfg.diffusion.target}, "
             f"{len(train_set)} training frames, {len(val_set) if val_set else 0} held-out frames for validation")
    result = fit(build_module, train_set, val_set, cfg.trainer, Path(cfg.out_dir), stage="diffusion",
                 run_config=to_dict(cfg), data_identity=train_set.store.identity(),
                 run_defaults=to_dict(type(cfg)()))
    log.info(f"train diffusion: step {result.global_step}, checkpoint {result.last_checkpoint}, "
             f"metrics in {Path(cfg.out_dir) / 'metrics.json'}")
    return 0
