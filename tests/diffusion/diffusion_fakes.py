"""Tiny render-output stores for the diffusion tests: discs in the SphereSpec colours on simple scenes.

The arrays, dtypes, dataset ``extra`` and episode meta follow the render-output contract
(``OUT/diffusion/`` kind ``diffusion_pairs``, ``OUT/susie/`` kind ``susie_pairs``).
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

import numpy as np

from genima.constants import LINK_NAMES, VIEW_ORDER
from genima.data.schema import DatasetInfo, EpisodeKey
from genima.data.store import EpisodeStore
from genima.targets.config import SphereSpec
from genima.targets.prompt import make_prompt
from genima.targets.tiling import tile

SPEC = asdict(SphereSpec())
TASKS = {"open_drawer": "open the drawer", "push_button": "push the red button"}


def disc(img: np.ndarray, u: float, v: float, r: float, color, stripe: bool = True) -> None:
    """Draw a disc with one black stripe through its middle (like a striped sphere) in place."""
    h, w = img.shape[:2]
    yy, xx = np.mgrid[0:h, 0:w]
    inside = (xx - u) ** 2 + (yy - v) ** 2 <= r * r
    img[inside] = color
    if stripe and r >= 3:
        img[inside & (np.abs(yy - v) < 0.5)] = 0


def scene(view: int, t: int, task: int, s: int) -> np.ndarray:
    """A gray gradient scene with a brown block that moves with time (so observations differ)."""
    img = np.empty((s, s, 3), np.uint8)
    img[:] = np.linspace(90, 160, s, dtype=np.uint8)[:, None, None]
    x = int(4 + (t * 2 + 5 * view + 7 * task) % (s - 12))
    img[s // 2: s // 2 + 6, x: x + 6] = (120, 80, 40)
    return img


def link_uv(view: int, t: int, link: int, task: int, s: int) -> np.ndarray:
    phase = 0.15 * t + view + 0.7 * link + 0.5 * task
    return np.array([s / 2 + s * 0.3 * np.cos(phase), s / 2 + s * 0.25 * np.sin(1.3 * phase + link)], np.float32)


def make_store(root: Path, kind: str = "diffusion_pairs", view_size: int = 32, episodes: int = 3, steps: int = 6,
               K: int = 2, tasks: dict[str, str] = TASKS, tiled: bool = True, still: int = 0) -> EpisodeStore:
    """Pairs as `genima render` writes them; ``tiled=False``: the views of each frame kept apart; ``still``:
    the scene stands still for the first ``still`` + 1 steps (their targets move on)."""
    layout = tile if tiled else np.stack
    info = DatasetInfo(kind=kind, fps=20, image_size=view_size,
                       extra={"K": K, "view_size": view_size, "tiled": tiled, "spheres": SPEC,
                              "view_order": list(VIEW_ORDER), "source": "tests"})
    store = EpisodeStore.create(root, info)
    s = view_size
    r = max(2.0, s / 10)
    for ti, (task, goal) in enumerate(tasks.items()):
        for e in range(episodes):
            obs, tgt, uv, vis, grip = [], [], [], [], []
            for t in range(steps):
                tt = min(t + K, steps - 1)
                g_open = int((tt + e) % 4 < 2)
                views_obs = np.stack([scene(v, max(t - still, 0), ti, s) for v in range(len(VIEW_ORDER))])
                views_tgt = views_obs.copy()
                if kind == "susie_pairs":
                    views_tgt = np.stack([scene(v, tt, ti, s) for v in range(len(VIEW_ORDER))])
                frame_uv = np.stack([[link_uv(v, tt + e, li, ti, s) for li in range(len(LINK_NAMES))]
                                     for v in range(len(VIEW_ORDER))])
                if kind == "diffusion_pairs":
                    for v in range(len(VIEW_ORDER)):
                        for li, link in enumerate(LINK_NAMES):
                            color = (SPEC["gripper_open_color"] if g_open else SPEC["gripper_closed_color"]) \
                                if link == "tcp" else SPEC["colors"][link]
                            disc(views_tgt[v], *frame_uv[v, li], r, color)
                obs.append(layout(views_obs))
                tgt.append(layout(views_tgt))
                uv.append(frame_uv)
                vis.append(np.ones((len(VIEW_ORDER), len(LINK_NAMES)), np.uint8))
                grip.append(g_open)
            meta = {"task": task, "goal": goal, "prompt": make_prompt(task, goal), "variation": 0, "seed": e}
            store.write(EpisodeKey(task, e), meta, {
                "observation": np.stack(obs), "target": np.stack(tgt), "sphere_uv": np.stack(uv).astype(np.float32),
                "sphere_visible": np.stack(vis), "target_gripper_open": np.array(grip, np.uint8)})
    return store


