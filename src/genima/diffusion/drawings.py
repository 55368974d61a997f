"""``genima draw data=RENDER_OUT checkpoint=DIR out_dir=OUT``: the controller's training samples, drawn by the
diffusion model instead of rendered (beyond the paper; docs/decisions.md, "Controller on drawn targets").

For every episode of ``RENDER_OUT/controller`` the diffusion model draws the targets of every step from that
step's observation in ``RENDER_OUT/diffusion`` (the tiled views at the model's view size, as the Genima agent
tiles them at test time, :class:`~genima.agents.controlled.DrawnTargetsAgent`). ``OUT/controller`` (kind
``controller_samples``) holds the drawn views at the controller's view size beside the source's joint state,
gripper and actions, so ``genima train controller data=OUT`` trains a controller on what it will read at test
time: the model's blurred spheres over the scene, where rendered samples show crisp striped spheres over random
backgrounds.

Episodes run in worker processes (one thread each, one loaded model each); each output episode is written
atomically, and a rerun skips the episodes already drawn, unless the checkpoint, the source or a setting
changed (:func:`genima.identity.check_same_run`). Each batch's noise comes from ``seed``, the episode and the
step, so results do not depend on the number of workers.
"""

from __future__ import annotations

import functools
import time
from pathlib import Path
from typing import Any

import numpy as np

from genima.config import save_resolved_config, to_dict
from genima.data.schema import DatasetInfo, EpisodeKey, SchemaError
from genima.data.store import EpisodeStore, remove_leftovers
from genima.diffusion.agent import DiffusionAgent, find_checkpoint
from genima.diffusion.config import DrawConfig
from genima.diffusion.module import as_views
from genima.fileio import content_digest
from genima.identity import CODE_KEY, check_same_run, code_identity
from genima.log import get_logger
from genima.seeding import derive_seed
from genima.targets.tiling import resize_views
from genima.workers import run_jobs

log = get_logger(__name__)

#: The render variants read, and the one written (the folder ``controller.inputs=genima`` trains on).
PAIRS, SAMPLES = "diffusion", "controller"
#: Settings that may differ between a run and its resume without changing the outputs.
_RESUME_FREE = ("workers", "data", "checkpoint", "out_dir")


def open_sources(cfg: DrawConfig) -> tuple[EpisodeStore, EpisodeStore]:
    """The render output's diffusion pairs and controller samples, refusing other kinds or mismatched episodes."""
    stores = []
    for variant, kind in ((PAIRS, "diffusion_pairs"), (SAMPLES, "controller_samples")):
        root = Path(cfg.data) / variant
        if not (root / "dataset.json").is_file():
            raise SchemaError(f"draw: {root} is not a dataset; data= must be a `genima render` out_dir with the "
                              f"'{PAIRS}' and '{SAMPLES}' variants")
        store = EpisodeStore(root)
        if store.info.kind != kind:
            raise SchemaError(f"{root}/dataset.json: kind is {store.info.kind!r}, expected {kind!r}")
        stores.append(store)
    pairs, samples = stores
    keys = samples.keys()
    missing = [str(k) for k in keys if k not in pairs]
    if missing:
        raise SchemaError(f"{pairs.root}: no diffusion pairs for episodes {missing[:5]} of {samples.root}")
    if not keys:
        raise SchemaError(f"{samples.root}: no episodes")
    return pairs, samples


def check_model(agent: DiffusionAgent, folder: Path, pairs: EpisodeStore) -> None:
    """Refuse a model that draws no spheres, or was trained on other views than ``pairs`` holds."""
    if agent.cfg.target != "spheres":
        raise SchemaError(f"{folder}: a '{agent.cfg.target}' checkpoint draws no target spheres; `genima draw` "
                          "needs a diffusion.target=spheres checkpoint")
    extra = pairs.info.extra
    if int(extra.get("view_size", 0)) != agent.view_size or bool(extra.get("tiled", True)) != agent.tiled:
        raise SchemaError(f"{pairs.root}: views of {extra.get('view_size')} px, tiled={extra.get('tiled')}, but "
                          f"{folder} was trained on {agent.view_size} px, tiled={agent.tiled}")


def draw_identity(cfg: DrawConfig, folder: Path, samples: EpisodeStore) -> dict[str, Any]:
    """What identifies the drawings: the model's weights, the source samples' render settings and our settings."""
    settings = {k: v for k, v in to_dict(cfg).items() if k not in _RESUME_FREE}
    return {**settings, "diffusion": content_digest(folder), "source": samples.info.extra.get("settings", {}),
            CODE_KEY: code_identity("draw")}


def open_output(cfg: DrawConfig, samples: EpisodeStore, identity: dict[str, Any]) -> EpisodeStore:
    """Create (or reopen to resume) ``OUT/controller``: the source's dataset info, with what drew it."""
    root = Path(cfg.out_dir) / SAMPLES
    extra = {**samples.info.extra, "variant": "controller_drawn", "drawn": identity, "source": str(samples.root)}
    info = DatasetInfo(kind=samples.info.kind, fps=samples.info.fps, image_size=samples.info.image_size,
                       cameras=samples.info.cameras, extra=extra)
    if (root / "dataset.json").is_file():
        recorded = EpisodeStore(root).info.extra.get("drawn")
        if check_same_run(root, recorded, identity, "drawings"):
            remove_leftovers(root)
            return EpisodeStore(root)
    return EpisodeStore.create(root, info)


def draw_episode(key: EpisodeKey, cfg: DrawConfig, agent: DiffusionAgent) -> int:
    """Draw every step of one episode into ``OUT/controller``; all or nothing."""
    pairs, samples = EpisodeStore(Path(cfg.data) / PAIRS), EpisodeStore(Path(cfg.data) / SAMPLES)
    out = EpisodeStore(Path(cfg.out_dir) / SAMPLES)
    with pairs.open(key) as p, samples.open(key) as s:
        if p.num_steps != s.num_steps:
            raise SchemaError(f"{pairs.root}: episode {key} has {p.num_steps} steps, {samples.root} {s.num_steps}")
        observations, prompt = np.asarray(p["observation"][()]), str(p.meta["prompt"])
        state = {n: np.asarray(s[n][()]) for n in ("joint_positions", "gripper_open", "actions")}
        size, meta = int(s["views"].shape[2]), dict(s.meta)
    writer = out.writer(key, meta)
    try:
        for start in range(0, len(observations), cfg.batch_size):
            batch = observations[start:start + cfg.batch_size]
            frames = batch if agent.tiled else batch.reshape(-1, *batch.shape[2:])
            drawn = agent.draw_tiled(frames, [prompt] * len(frames), cfg.steps,
                                     derive_seed(cfg.seed, "draw", key, start) % 2**31)
            for i, views in enumerate(as_views(drawn, len(batch))):
                t = start + i
                writer.append(views=resize_views(views, size), **{n: a[t] for n, a in state.items()})
    except BaseException:
        writer.abort()
        raise
    writer.commit()
    return len(observations)


class DrawWorker:
    """Draws episodes in one process (a worker of :func:`genima.workers.run_jobs`); loads the model once."""

    def __init__(self, cfg: DrawConfig):
        self.cfg = cfg
        self.agent: DiffusionAgent | None = None

    def __call__(self, key: EpisodeKey) -> int:
        if self.agent is None:
            self.agent = DiffusionAgent.load(self.cfg.checkpoint)
        return draw_episode(key, self.cfg, self.agent)

    def close(self) -> None:
        self.agent = None


def run(cfg: DrawConfig) -> int:
    pairs, samples = open_sources(cfg)
    folder = find_checkpoint(cfg.checkpoint)
    check_model(DiffusionAgent.load(folder), folder, pairs)
    cfg.checkpoint = str(folder)  # every worker draws with this checkpoint, even if training goes on
    out = open_output(cfg, samples, draw_identity(cfg, folder, samples))
    save_resolved_config(cfg, cfg.out_dir)
    keys = samples.keys()
    todo = [k for k in keys if k not in out]
    if len(todo) < len(keys):
        log.info("resuming: %d of %d episodes already drawn", len(keys) - len(todo), len(keys))
    if not todo:
        return 0
    steps = {}
    for k in todo:
        with samples.open(k) as r:
            steps[k] = r.num_steps
    t0 = time.perf_counter()
    workers = min(cfg.workers, len(todo))
    try:
        run_jobs(todo, functools.partial(DrawWorker, cfg), workers if workers > 1 else 0,
                 lambda key, n, attempts: None, desc="draw", unit="step", weight=lambda key, n: n,
                 total=sum(steps.values()))
    except BaseException:
        remove_leftovers(out.root)
        raise
    dt = time.perf_counter() - t0
    log.info("drew %d episodes, %d steps with %s in %.1f s into %s", len(todo), sum(steps.values()), folder, dt,
             out.root)
    return 0
