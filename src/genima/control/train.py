"""``genima train controller data=OUT out_dir=DIR [overrides]``: train ACT or Diffusion Policy.

``data`` is the output root of ``genima render``; the store read depends on ``controller.inputs``:
``OUT/controller`` (genima: spheres over random backgrounds), ``OUT/controller_full_context`` (spheres over
the observation, paper ablation) or ``OUT/controller_rgb`` (the plain observation: with ``backend=act`` the
paper's ACT baseline, with ``backend=diffusion-policy`` its Diffusion Policy baseline). ``data`` may also be a
``genima draw`` output, the diffusion agent's own drawings of the same frames. ``controller.raw_views`` appends
those cameras' raw observation, read from ``raw_data/controller_rgb`` (default ``data``), after the views.
Training runs through :func:`genima.training.fit` (Lightning: bf16, DDP, atomic checkpoints, exact resume),
which builds the module after seeding; every checkpoint has a controller folder beside it
(``out_dir/checkpoints/step-N/``: ``config.json`` + ``model.safetensors``), and ``Controller.load(out_dir)``
loads the newest (``checkpoints/last``).
"""

from __future__ import annotations

import copy
from pathlib import Path

from genima.config import to_dict
from genima.control.config import INPUT_FOLDERS, TrainControllerConfig, raw_view_indices, view_indices
from genima.control.dataset import ControllerDataset, index_episodes, open_controller_store
from genima.control.module import ControllerModule
from genima.control.normalize import compute_stats
from genima.data.language import build_language_encoder
from genima.data.schema import EpisodeKey, SchemaError
from genima.data.store import EpisodeStore
from genima.log import get_logger
from genima.seeding import rng

log = get_logger(__name__)


def controller_store_path(data: str | Path, inputs: str) -> Path:
    """The store under the render output root ``data`` for ``controller.inputs``, or a clear error."""
    root = Path(data)
    path = root / INPUT_FOLDERS[inputs]
    if not (path / "dataset.json").is_file():
        found = [p.name for p in root.iterdir() if (p / "dataset.json").is_file()] if root.is_dir() else []
        raise SchemaError(f"train controller: controller.inputs={inputs} reads {path}, which is not a dataset "
                          f"(render outputs found in {root}: {found or 'none'}); run `genima render` first or "
                          "set data= to the render out_dir")
    return path


def split_episodes(keys: list[EpisodeKey], val_fraction: float, seed: int) -> tuple[list[EpisodeKey], list]:
    """Hold out whole episodes (at least one when there are two or more and ``val_fraction`` > 0)."""
    n_val = 0 if val_fraction <= 0 or len(keys) < 2 else max(1, round(val_fraction * len(keys)))
    order = rng(seed, "controller-val-split").permutation(len(keys))
    val = sorted(keys[i] for i in order[:n_val])
    return [k for k in keys if k not in set(val)], val


def run(cfg: TrainControllerConfig) -> int:
    from genima.training import fit

    c = copy.deepcopy(cfg.controller)
    if c.vision.norm == "auto":
        c.vision.norm = "frozen_bn" if c.vision.pretrained_backbone else "group_norm"
    root = controller_store_path(cfg.data, c.inputs)
    store = open_controller_store(root)
    train_keys, val_keys = split_episodes(store.keys(), cfg.val_fraction, cfg.trainer.seed)
    views = view_indices(c.views)
    raw_views = raw_view_indices(c)
    raw_root = controller_store_path(cfg.raw_data or cfg.data, "rgb") if raw_views else None
    index, _, view_size = index_episodes(store, train_keys + val_keys)
    encoder = build_language_encoder(c.language.encoder, c.language.dim, c.language.clip_model)
    goals = sorted({e.goal for e in index})
    embeddings = dict(zip(goals, encoder.encode(goals), strict=True))
    stats = compute_stats(store, train_keys, c.action_mode)
    train_set = ControllerDataset(root, train_keys, c.chunk_size, embeddings, c.augment, views, c.action_mode,
                                  raw_root, raw_views)
    val_set = (ControllerDataset(root, val_keys, c.chunk_size, embeddings, None, views, c.action_mode, raw_root,
                                 raw_views) if val_keys else None)
    num_views = train_set.num_views
    raw = f" + raw {c.raw_views} from {raw_root}" if raw_views else ""
    log.info(f"train controller ({c.backend}, inputs={c.inputs}): {len(train_keys)} episodes / {len(train_set)} "
             f"windows for training, {len(val_keys)} episodes for validation; views {c.views}{raw} of "
             f"{view_size}px; {len(goals)} goals")
    identity = store.identity() + (f"+{EpisodeStore(raw_root).identity()}" if raw_root else "")
    render = store.info.extra.get("render")

    def build_module() -> ControllerModule:
        return ControllerModule(c, stats, encoder.dim, num_views, view_size, source=str(root), render=render)

    run_cfg = copy.deepcopy(cfg)
    run_cfg.controller = c
    result = fit(build_module, train_set, val_set, cfg.trainer, cfg.out_dir, stage="controller",
                 run_config=to_dict(run_cfg), data_identity=identity, run_defaults=to_dict(type(cfg)()))
    loss = result.metrics.get("train/loss", float("nan"))
    log.info(f"train controller: step {result.global_step}, train/loss {loss:.4g}; checkpoint "
             f"{result.last_checkpoint} (load with genima.control.policy.Controller.load('{cfg.out_dir}'))")
    return 0
