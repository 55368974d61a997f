"""Random backgrounds behind the controller's target spheres (paper §2.2, Fig. 3).

The controller must follow the spheres and ignore everything else, so its training views show the spheres
over random images. No texture set can be downloaded here, so we generate them: noise, stripes, checkers,
gradients, random shapes and colours, and crops of *other* episodes' frames; or take any folder of user
images (``render.backgrounds.folder``). A background is drawn fresh per view per frame from a seeded
``numpy`` Generator, so a render is deterministic.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from genima.errors import GenimaError
from genima.targets.config import BACKGROUND_KINDS, BackgroundConfig

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".webp")


class BackgroundError(GenimaError, ValueError):
    """A background folder or setting that cannot be used."""


def _colour(rng: np.random.Generator, n: int = 1) -> np.ndarray:
    return rng.integers(0, 256, size=(n, 3)).astype(np.float32)


def _coords(size: int) -> tuple[np.ndarray, np.ndarray]:
    y, x = np.mgrid[0:size, 0:size].astype(np.float32)
    return x, y


def noise(rng: np.random.Generator, size: int) -> np.ndarray:
    """Per-pixel or smooth (upsampled coarse grid) colour noise."""
    cells = int(rng.choice([size, max(2, size // 4), max(2, size // 16), 3]))
    grid = rng.integers(0, 256, size=(cells, cells, 3), dtype=np.uint8)
    if cells == size:
        return grid
    return np.asarray(Image.fromarray(grid).resize((size, size), Image.BICUBIC))


def stripes(rng: np.random.Generator, size: int) -> np.ndarray:
    """Parallel bands of two colours at a random angle and period."""
    x, y = _coords(size)
    angle = rng.uniform(0, np.pi)
    period = rng.uniform(3, size / 2)
    phase = (x * np.cos(angle) + y * np.sin(angle)) / period + rng.uniform()
    a, b = _colour(rng, 2)
    on = (np.floor(phase) % 2 == 0)[..., None]
    return np.where(on, a, b).astype(np.uint8)


def checkers(rng: np.random.Generator, size: int) -> np.ndarray:
    """A (possibly rotated) checkerboard of two colours."""
    x, y = _coords(size)
    angle = rng.uniform(0, np.pi / 2)
    cell = rng.uniform(3, size / 3)
    u = (x * np.cos(angle) + y * np.sin(angle)) / cell
    v = (-x * np.sin(angle) + y * np.cos(angle)) / cell
    a, b = _colour(rng, 2)
    on = ((np.floor(u) + np.floor(v)) % 2 == 0)[..., None]
    return np.where(on, a, b).astype(np.uint8)


def gradient(rng: np.random.Generator, size: int) -> np.ndarray:
    """A linear or radial blend between two colours."""
    x, y = _coords(size)
    if rng.uniform() < 0.5:
        angle = rng.uniform(0, 2 * np.pi)
        s = x * np.cos(angle) + y * np.sin(angle)
    else:
        cx, cy = rng.uniform(0, size, 2)
        s = np.hypot(x - cx, y - cy)
    s = (s - s.min()) / max(float(np.ptp(s)), 1e-6)
    a, b = _colour(rng, 2)
    return (a + s[..., None] * (b - a)).astype(np.uint8)


def shapes(rng: np.random.Generator, size: int) -> np.ndarray:
    """Random rectangles, ellipses and thick lines of random colours on a random base colour."""
    img = Image.new("RGB", (size, size), tuple(int(c) for c in _colour(rng)[0]))
    draw = ImageDraw.Draw(img)
    for _ in range(int(rng.integers(3, 16))):
        colour = tuple(int(c) for c in _colour(rng)[0])
        x0, y0 = rng.uniform(-0.2, 1.0, 2) * size
        w, h = rng.uniform(0.05, 0.6, 2) * size
        box = [float(x0), float(y0), float(x0 + w), float(y0 + h)]
        kind = rng.integers(0, 3)
        if kind == 0:
            draw.rectangle(box, fill=colour)
        elif kind == 1:
            draw.ellipse(box, fill=colour)
        else:
            draw.line(box, fill=colour, width=max(1, int(rng.uniform(0.01, 0.08) * size)))
    return np.asarray(img)


def random_crop(rng: np.random.Generator, image: np.ndarray, size: int) -> np.ndarray:
    """A random square crop (20-100 % of the shorter side), resized to ``size``, maybe mirrored."""
    h, w = image.shape[:2]
    side = max(1, int(min(h, w) * rng.uniform(0.2, 1.0)))
    y0 = int(rng.integers(0, h - side + 1))
    x0 = int(rng.integers(0, w - side + 1))
    crop = np.ascontiguousarray(image[y0:y0 + side, x0:x0 + side, :3])
    out = np.asarray(Image.fromarray(crop).resize((size, size), Image.BILINEAR))
    return out[:, ::-1].copy() if rng.uniform() < 0.5 else out


GENERATORS = {"noise": noise, "stripes": stripes, "checkers": checkers, "gradient": gradient, "shapes": shapes}


@dataclass
class FramePool:
    """Frames of demonstration episodes for the ``frames`` kind, tagged with their episode (a view's own
    episode is never used behind it)."""

    frames: list[np.ndarray] = field(default_factory=list)
    episodes: list[str] = field(default_factory=list)

    def pick(self, rng: np.random.Generator, exclude: str | None) -> np.ndarray | None:
        allowed = [i for i, e in enumerate(self.episodes) if e != exclude]
        if not allowed:
            return None
        return self.frames[allowed[int(rng.integers(0, len(allowed)))]]


def load_folder(folder: str | Path) -> list[Path]:
    """The image files of a user background folder (sorted, so runs are deterministic)."""
    path = Path(folder)
    if not path.is_dir():
        raise BackgroundError(f"render.backgrounds.folder: {path} is not a directory")
    files = sorted(p for p in path.rglob("*") if p.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise BackgroundError(f"render.backgrounds.folder: no images ({', '.join(IMAGE_SUFFIXES)}) in {path}")
    return files


class BackgroundSource:
    """Draws backgrounds as configured: from user images when ``folder`` is set, else from the kinds."""

    def __init__(self, cfg: BackgroundConfig, pool: FramePool | None = None):
        bad = [k for k in cfg.kinds if k not in BACKGROUND_KINDS]
        if bad or not cfg.kinds:
            raise BackgroundError(f"render.backgrounds.kinds: {cfg.kinds} must be a non-empty subset of "
                                  f"{list(BACKGROUND_KINDS)}")
        if not 0 <= cfg.blend_min <= cfg.blend_max <= 1:
            raise BackgroundError(f"render.backgrounds: need 0 <= blend_min <= blend_max <= 1, got "
                                  f"{cfg.blend_min}, {cfg.blend_max}")
        self.cfg = cfg
        self.pool = pool or FramePool()
        self.files = load_folder(cfg.folder) if cfg.folder else []
        self._cache: dict[int, np.ndarray] = {}

    def _user_image(self, i: int) -> np.ndarray:
        if i not in self._cache:
            try:
                with Image.open(self.files[i]) as im:
                    self._cache[i] = np.asarray(im.convert("RGB"))
            except OSError as exc:
                raise BackgroundError(f"background image {self.files[i]}: cannot be read ({exc})") from None
            if len(self._cache) > 256:
                self._cache.pop(next(iter(self._cache)))
        return self._cache[i]

    def sample(self, rng: np.random.Generator, size: int, exclude: str | None = None) -> np.ndarray:
        """One (size, size, 3) uint8 background."""
        if self.files:
            return random_crop(rng, self._user_image(int(rng.integers(0, len(self.files)))), size)
        kind = self.cfg.kinds[int(rng.integers(0, len(self.cfg.kinds)))]
        if kind == "frames":
            frame = self.pool.pick(rng, exclude)
            if frame is not None:
                return random_crop(rng, frame, size)
            generated = [k for k in self.cfg.kinds if k != "frames"] or list(GENERATORS)
            kind = generated[int(rng.integers(0, len(generated)))]
        return GENERATORS[kind](rng, size)

    def blend(self, rng: np.random.Generator) -> float:
        """Sphere opacity ``b ~ U(blend_min, blend_max)`` (paper: U(0.7, 1.0))."""
        return float(rng.uniform(self.cfg.blend_min, self.cfg.blend_max))
