"""Rollout videos: the four current views beside the target tiles the agent drew, one frame per step.

Frames are streamed to an mp4 (H.264 through imageio-ffmpeg) under a temporary name and renamed when the
episode ends, so an interrupted run never leaves a half video behind.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image, ImageDraw

from genima.agents.base import Observation
from genima.fileio import atomic_path

#: Height of the two-line caption strip above each frame, pixels.
CAPTION_PX = 26
#: Views are shown at least this large (nearest-neighbour upscaling of small tiny-profile images).
MIN_VIEW_PX = 128


def grid(views: np.ndarray) -> np.ndarray:
    """(4, H, W, 3) views -> one (2H, 2W, 3) image in VIEW_ORDER (TL, TR, BL, BR), for display."""
    v = np.asarray(views)
    if v.shape[0] != 4:
        raise ValueError(f"expected 4 views, got {v.shape[0]}")
    return np.concatenate([np.concatenate([v[0], v[1]], axis=1), np.concatenate([v[2], v[3]], axis=1)], axis=0)


def _fit(img: np.ndarray, height: int) -> np.ndarray:
    if img.shape[0] == height:
        return img
    w = round(img.shape[1] * height / img.shape[0])
    return np.asarray(Image.fromarray(img).resize((w, height), Image.NEAREST))


def compose_frame(observation: Observation, targets: np.ndarray | None, caption: str = "") -> np.ndarray:
    """Observation tiles on the left, the drawn target tiles (or a grey panel) on the right, a caption on top."""
    obs = grid(observation.views)
    obs = _fit(obs, max(obs.shape[0], 2 * MIN_VIEW_PX))
    if targets is None:
        right = np.full_like(obs, 40)
    else:
        t = np.asarray(targets)
        right = _fit(grid(t) if t.ndim == 4 else t, obs.shape[0])
    body = np.concatenate([obs, np.full((obs.shape[0], 4, 3), 255, np.uint8), right], axis=1)
    frame = np.zeros((body.shape[0] + CAPTION_PX, body.shape[1], 3), np.uint8)
    frame[CAPTION_PX:] = body
    img = Image.fromarray(frame)
    draw = ImageDraw.Draw(img)
    draw.text((3, 1), caption, fill=(255, 255, 255))
    draw.text((3, 13), "observation", fill=(180, 180, 180))
    draw.text((obs.shape[1] + 7, 13), "drawn targets" if targets is not None else "no targets", fill=(255, 220, 0))
    out = np.asarray(img)
    # H.264 wants even sizes.
    return out[: out.shape[0] // 2 * 2, : out.shape[1] // 2 * 2]


class VideoWriter:
    """Collects frames of one episode; :meth:`close` writes ``path`` (mp4) atomically."""

    def __init__(self, path: str | Path, fps: int, label: str = ""):
        self.path, self.fps, self.label = Path(path), fps, label
        self.frames: list[np.ndarray] = []

    def add(self, observation: Observation, targets: np.ndarray | None) -> None:
        caption = f"{self.label}  step {observation.step}  {observation.goal}"
        self.frames.append(compose_frame(observation, targets, caption))

    def close(self, outcome: str = "") -> Path | None:
        if not self.frames:
            return None
        import imageio.v2 as imageio

        if outcome:  # hold the last frame for half a second with the outcome in the caption
            last = Image.fromarray(self.frames[-1].copy())
            ImageDraw.Draw(last).rectangle((0, 0, last.width, 11), fill=(0, 90, 0) if outcome == "success"
                                           else (120, 0, 0))
            ImageDraw.Draw(last).text((3, 1), f"{self.label}  {outcome}", fill=(255, 255, 255))
            self.frames += [np.asarray(last)] * max(1, self.fps // 2)
        with atomic_path(self.path, suffix=".mp4") as tmp:
            writer: Any = imageio.get_writer(tmp, fps=self.fps, codec="libx264", quality=7, macro_block_size=1,
                                             ffmpeg_log_level="error", pixelformat="yuv420p")
            try:
                for f in self.frames:
                    writer.append_data(f)
            finally:
                writer.close()
        self.frames.clear()
        return self.path


def save_targets(out_dir: str | Path, targets: list[np.ndarray]) -> list[Path]:
    """Save each query's drawn target image as ``query_XXX.png`` in ``out_dir``."""
    out_dir = Path(out_dir)
    paths = []
    for i, t in enumerate(targets):
        t = grid(t) if t.ndim == 4 else t
        path = out_dir / f"query_{i:03d}.png"
        with atomic_path(path, suffix=".png") as tmp:
            Image.fromarray(np.ascontiguousarray(t)).save(tmp)
        paths.append(path)
    return paths
