"""Tiny ``controller_samples`` stores built by the tests themselves (the layout `genima render` writes)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from genima.config import to_dict
from genima.constants import VIEW_ORDER
from genima.control.config import ControllerConfig
from genima.data.schema import DatasetInfo, EpisodeKey
from genima.data.store import EpisodeStore
from genima.targets.config import RenderConfig

GOALS = ("open the top drawer", "open the bottom drawer")


def make_controller_store(root: Path, episodes: int = 3, steps: int = 10, size: int = 32, seed: int = 0,
                          goals: tuple[str, ...] = GOALS) -> EpisodeStore:
    """Episodes whose views show a bright square at a place that depends on the future joint target, so the
    views carry the information the controller must read (as the target spheres do)."""
    g = np.random.default_rng(seed)
    store = EpisodeStore.create(root, DatasetInfo(kind="controller_samples", fps=20, image_size=size,
                                                  extra={"K": 4, "view_size": size,
                                                         "render": to_dict(RenderConfig(K=4, view_size=size))}))
    for e in range(episodes):
        t = np.linspace(0, 1, steps)[:, None]
        start, end = g.uniform(-1, 1, 7), g.uniform(-1, 1, 7)
        joints = start + (end - start) * t
        gripper = (t[:, 0] < 0.6).astype(np.uint8)
        actions = np.concatenate([np.vstack([joints[1:], joints[-1:]]), gripper[:, None]], axis=1)
        views = np.zeros((steps, len(VIEW_ORDER), size, size, 3), np.uint8)
        for s in range(steps):
            target = joints[min(s + 4, steps - 1)]
            for v in range(len(VIEW_ORDER)):
                cx = int((target[v] + 1) / 2 * (size - 8))
                cy = int((target[v + 3] + 1) / 2 * (size - 8))
                views[s, v, cy:cy + 8, cx:cx + 8] = (255, 40 * v, 255 * gripper[s])
        store.write(EpisodeKey("open_drawer", e), {"task": "open_drawer", "goal": goals[e % len(goals)]},
                    {"views": views, "joint_positions": joints, "gripper_open": gripper, "actions": actions})
    return store


def tiny_controller_config(backend: str = "act", chunk_size: int = 4) -> ControllerConfig:
    cfg = ControllerConfig(backend=backend, chunk_size=chunk_size)
    cfg.vision.width = 8
    cfg.act.hidden_dim, cfg.act.ff_dim, cfg.act.num_heads = 32, 64, 2
    cfg.act.enc_layers = cfg.act.dec_layers = cfg.act.vae_enc_layers = 1
    cfg.language.dim = 32
    cfg.diffusion_policy.down_dims = [16, 32]
    cfg.diffusion_policy.view_feature_dim = 16
    cfg.diffusion_policy.step_embed_dim = 16
    cfg.diffusion_policy.train_steps = cfg.diffusion_policy.inference_steps = 10
    return cfg


def tiny_batch(store: EpisodeStore, cfg: ControllerConfig, lang_dim: int = 32, n: int = 8) -> dict:
    """A collated batch of the first ``n`` windows (no augmentation), goals embedded by the hashed encoder."""
    import torch

    from genima.control.dataset import ControllerDataset
    from genima.data.language import HashedTextEncoder

    emb = dict(zip(GOALS, HashedTextEncoder(lang_dim).encode(list(GOALS)), strict=True))
    ds = ControllerDataset(store.root, store.keys(), cfg.chunk_size, emb)
    return torch.utils.data.default_collate([ds[i] for i in range(n)])


def train_tiny_controller(root: Path, inputs: str = "genima", folder: str = "controller",
                          views: list[str] | None = None, steps: int = 2, data: Path | None = None,
                          raw_views: list[str] | None = None) -> Path:
    """A real `genima train controller` run (``steps`` steps) of a tiny ACT on a tiny store of the given inputs
    (and ``controller.views``, ``controller.raw_views`` from a raw store beside it), or on the render outputs in
    ``data``; returns its out_dir. Called again with more steps, it resumes."""
    from genima.control.config import TrainControllerConfig
    from genima.control.train import run as train

    if data is None and not (root / "targets" / folder / "dataset.json").is_file():
        make_controller_store(root / "targets" / folder, episodes=2, steps=8, size=32)
    if raw_views and not (root / "targets" / "controller_rgb" / "dataset.json").is_file():
        make_controller_store(root / "targets" / "controller_rgb", episodes=2, steps=8, size=32, seed=1)
    cfg = TrainControllerConfig(data=str(data or root / "targets"), out_dir=str(root / f"ckpt_{inputs}"),
                                controller=tiny_controller_config(chunk_size=4))
    cfg.controller.inputs = inputs
    if views is not None:
        cfg.controller.views = list(views)
    cfg.controller.raw_views = list(raw_views or [])
    cfg.trainer.max_steps, cfg.trainer.batch_size, cfg.trainer.val_every_n_steps = steps, 4, 1000
    cfg.trainer.checkpoint_every_n_steps, cfg.trainer.tracking.wandb, cfg.trainer.tracking.local = 1, "disabled", "none"
    train(cfg)
    return root / f"ckpt_{inputs}"
