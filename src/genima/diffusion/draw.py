"""``genima draw data=RENDER_OUT checkpoint=DIR out_dir=OUT``: what the diffusion agent draws on the training
frames, stored as controller samples, so the controller can be trained on the targets it will be given.

Deviation from the paper (§2, appendix): the paper's controller is trained on ground-truth spheres only, which
a fine-tuned SD-Turbo draws crisply. Our from-scratch 1-step ``pixel`` model draws them as softer, fainter
blobs with stray colour, which a controller that has only seen crisp renders may read differently.
``genima train controller drawn_data=OUT`` mixes these drawings into its training views (``drawn_fraction``);
the actions, joint states and goals stay those of the demonstrations. Measured on the tiny profile it did not
help (docs/results.md, round 6), so the default pipeline does not use it.

Each output episode has the key, meta and arrays of ``data/controller``'s episode, with ``views`` replaced by
the drawing of the same step: the tiled observation of ``data/diffusion`` drawn on exactly as the Genima agent
draws in closed loop (:class:`genima.agents.controlled.DrawnTargetsAgent`: same prompt, same sampling steps),
untiled and resized to the controller's view size. Noise seeds come from ``seed``, the episode and the batch,
so the output does not depend on ``workers``. Episodes are written atomically and a rerun skips those done.
"""

from __future__ import annotations

import dataclasses
import multiprocessing as mp
import time
from pathlib import Path
from typing import Any

import numpy as np

from genima.config import save_resolved_config, to_dict
from genima.data.schema import DatasetInfo, EpisodeKey, SchemaError
from genima.data.store import EpisodeStore, remove_leftovers
from genima.diffusion.config import DrawConfig
from genima.errors import GenimaError
from genima.fileio import replace_stale
from genima.log import get_logger, progress
from genima.seeding import derive_seed, limit_threads
from genima.targets.tiling import resize_views, untile

log = get_logger(__name__)
_WORKER: dict[str, Any] = {}


class DrawError(GenimaError):
    pass


def _stores(cfg: DrawConfig) -> tuple[EpisodeStore, EpisodeStore]:
    from genima.control.dataset import open_controller_store
    from genima.diffusion.data import open_pairs

    root = Path(cfg.data)
    pairs = open_pairs(root / "diffusion", "spheres")
    controller = open_controller_store(root / "controller")
    return pairs, controller


def select_keys(store: EpisodeStore, episodes_per_task: int) -> list[EpisodeKey]:
    """Every episode, or the first ``episodes_per_task`` of each task by index."""
    keys = store.keys()
    if episodes_per_task:
        keys = [k for t in store.tasks() for k in sorted(store.keys(t), key=lambda k: k.index)[:episodes_per_task]]
    return keys


def draw_episode(key: EpisodeKey, cfg: DrawConfig, agent: Any, pairs: EpisodeStore, controller: EpisodeStore,
                 out: EpisodeStore) -> int:
    """Draw every step of one episode and write it into ``out``; all or nothing."""
    with controller.open(key) as r:
        meta, arrays = r.meta, r.read_all()
    with pairs.open(key) as r:
        observations = r["observation"][()]
    T, view_size = arrays["views"].shape[0], arrays["views"].shape[2]
    if len(observations) != T:
        raise DrawError(f"episode {key}: {pairs.root} has {len(observations)} steps, {controller.root} has {T}")
    prompt = agent.prompt_for(meta["goal"], task=meta["task"])
    drawn = np.empty_like(arrays["views"])
    for start in range(0, T, cfg.batch_size):
        batch = observations[start:start + cfg.batch_size]
        seed = derive_seed(cfg.seed, "draw", str(key), start) % (2**31)
        tiles = agent.draw_tiled(batch, [prompt] * len(batch), cfg.steps, seed)
        drawn[start:start + len(batch)] = np.stack([resize_views(untile(t), view_size) for t in tiles])
    out.write(key, {**meta, "drawn_by": str(cfg.checkpoint)}, {**arrays, "views": drawn})
    return T


def _init_worker(cfg_dict: dict[str, Any]) -> None:
    from genima.config import from_dict
    from genima.diffusion.agent import DiffusionAgent

    limit_threads(1)
    cfg = from_dict(DrawConfig, cfg_dict, "draw worker")
    _WORKER.update(cfg=cfg, agent=DiffusionAgent.load(cfg.checkpoint), stores=(*_stores(cfg),
                                                                               EpisodeStore(cfg.out_dir)))


def _work(key: EpisodeKey) -> int:
    return draw_episode(key, _WORKER["cfg"], _WORKER["agent"], *_WORKER["stores"])


def open_output(cfg: DrawConfig, controller: EpisodeStore, checkpoint: Path) -> EpisodeStore:
    """Create the output store, or reopen it for resuming when it was drawn with the same settings."""
    settings = {"data": str(Path(cfg.data).resolve()), "checkpoint": str(checkpoint.resolve()),
                "steps": cfg.steps, "seed": cfg.seed, "batch_size": cfg.batch_size}
    info = DatasetInfo(kind=controller.info.kind, fps=controller.info.fps, image_size=controller.info.image_size,
                       cameras=controller.info.cameras,
                       extra={**controller.info.extra, "variant": "controller_drawn", "draw": settings})
    root = Path(cfg.out_dir)
    if (root / "dataset.json").is_file():
        old = EpisodeStore(root).info.extra.get("draw")
        if old != settings:
            reason = f"drawn earlier with other settings ({old})"
            if not replace_stale(root, reason):
                raise DrawError(f"{root}: {reason}; use another out_dir or delete it")
        else:
            remove_leftovers(root)
    return EpisodeStore.create(root, info)


def run(cfg: DrawConfig) -> int:
    from genima.diffusion.agent import DiffusionAgent, find_checkpoint

    checkpoint = find_checkpoint(cfg.checkpoint)
    agent = DiffusionAgent.load(checkpoint)
    if agent.cfg.target != "spheres":
        raise SchemaError(f"{checkpoint}: a '{agent.cfg.target}' checkpoint draws no spheres")
    pairs, controller = _stores(cfg)
    if int(pairs.info.extra.get("view_size", 0)) != agent.view_size:
        raise SchemaError(f"{pairs.root}: view_size {pairs.info.extra.get('view_size')} but {checkpoint} was "
                          f"trained at {agent.view_size}")
    keys = select_keys(controller, cfg.episodes_per_task)
    missing = [str(k) for k in keys if k not in pairs]
    if missing:
        raise DrawError(f"{pairs.root}: episodes {missing} are missing (they are in {controller.root}); render both "
                        "variants from the same demos")
    out = open_output(cfg, controller, checkpoint)
    save_resolved_config(cfg, cfg.out_dir)
    todo = [k for k in keys if k not in out]
    if len(todo) < len(keys):
        log.info("resuming: %d of %d episodes already drawn", len(keys) - len(todo), len(keys))
    cfg = dataclasses.replace(cfg, checkpoint=str(checkpoint))
    steps = {}
    for k in todo:
        with controller.open(k) as r:
            steps[k] = r.num_steps
    bar = progress(total=sum(steps.values()), desc="draw", unit="step")
    t0 = time.perf_counter()
    workers = min(cfg.workers, len(todo))
    try:
        if workers <= 1:
            for key in todo:
                bar.update(draw_episode(key, cfg, agent, pairs, controller, out))
        else:
            with mp.get_context("spawn").Pool(workers, initializer=_init_worker, initargs=(to_dict(cfg),)) as p:
                for n in p.imap_unordered(_work, todo):
                    bar.update(n)
    except BaseException:
        remove_leftovers(out.root)
        raise
    finally:
        bar.close()
    dt = time.perf_counter() - t0
    total = sum(steps.values())
    log.info("drew %d episodes, %d steps in %.1f s (%.1f steps/s) into %s", len(todo), total, dt,
             total / max(dt, 1e-9), cfg.out_dir)
    return 0
