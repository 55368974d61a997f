"""``genima sim preview task=NAME seed=S out=FILE.png``: the four views of a task's first frame, tiled.

Tiling follows :data:`genima.constants.VIEW_ORDER` (wrist, front / right_shoulder, left_shoulder).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from genima.constants import VIEW_ORDER
from genima.fileio import atomic_path
from genima.log import get_logger
from genima.sim.config import PreviewConfig

log = get_logger("genima.sim.preview")


def tile_views(views: np.ndarray) -> np.ndarray:
    """(4, H, W, 3) in VIEW_ORDER -> (2H, 2W, 3): top-left, top-right, bottom-left, bottom-right."""
    return np.concatenate([np.concatenate(views[:2], axis=1), np.concatenate(views[2:4], axis=1)], axis=0)


def run(cfg: PreviewConfig) -> int:
    from PIL import Image

    from genima.sim.env import PandaEnv

    env = PandaEnv(cfg.task, cfg.sim)
    obs, info = env.reset(seed=cfg.seed)
    out = Path(cfg.out)
    with atomic_path(out, suffix=out.suffix or ".png") as tmp:
        Image.fromarray(tile_views(obs["rgb"])).save(tmp, format="PNG")
    env.close()
    log.info(f"{out}: {cfg.task} seed {cfg.seed} ({info['goal']!r}); tiles: {', '.join(VIEW_ORDER)}")
    return 0
