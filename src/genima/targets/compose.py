"""Putting rendered spheres on images: over the real observation (diffusion targets, full-context controller
data) or over random backgrounds (controller data, and the eval ``oracle`` agent, through the same code).

Spheres are drawn on top of the scene (never occluded by it) and depth-tested only against each other
(paper §2.1; the authors' renderer replaced its background pixels with the RGB image).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from genima.camera import Camera
from genima.seeding import rng as seeded_rng
from genima.targets.backgrounds import BackgroundSource
from genima.targets.config import BackgroundConfig, SphereSpec
from genima.targets.renderer import SphereRenderer, make_renderer


def composite(rgba: np.ndarray, background: np.ndarray, blend: float | np.ndarray = 1.0) -> np.ndarray:
    """``blend * (spheres over background) + (1 - blend) * background`` for premultiplied ``rgba``.

    ``rgba`` (..., H, W, 4) uint8 premultiplied, ``background`` (..., H, W, 3) uint8, ``blend`` a scalar or one
    value per leading index (e.g. per view). With ``a`` the coverage, a sphere pixel becomes
    ``bg + blend * (rgb - a * bg)``: at full coverage ``blend*sphere + (1-blend)*bg`` (paper appendix).
    """
    rgb = rgba[..., :3].astype(np.float32)
    a = rgba[..., 3:4].astype(np.float32) / 255.0
    bg = background.astype(np.float32)
    b = np.asarray(blend, dtype=np.float32)
    b = b.reshape(b.shape + (1,) * (rgb.ndim - b.ndim))
    out = bg + b * (rgb - a * bg)
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)


def spheres_over_backgrounds(rgba: np.ndarray, rng: np.random.Generator, source: BackgroundSource,
                             exclude: str | None = None) -> np.ndarray:
    """(V, s, s, 4) rendered spheres -> (V, s, s, 3) over a fresh random background each, blended with
    ``b ~ U(blend_min, blend_max)`` drawn per view."""
    size = rgba.shape[1]
    out = np.empty((*rgba.shape[:3], 3), np.uint8)
    for v in range(len(rgba)):
        bg = source.sample(rng, size, exclude)
        out[v] = composite(rgba[v], bg, source.blend(rng))
    return out


def background_rng(seed: int, key: str, step: int) -> np.random.Generator:
    """The Generator of one frame's backgrounds: fresh per (seed, episode, step), views drawn in order."""
    return seeded_rng(seed, "backgrounds", key, step)


_DEFAULT_RENDERERS: dict[str, SphereRenderer] = {}


def render_controller_views(cameras: Sequence[Camera], link_poses: np.ndarray, gripper_open: bool,
                            rng: np.random.Generator, spec: SphereSpec | None = None,
                            backgrounds: BackgroundConfig | None = None,
                            renderer: SphereRenderer | None = None,
                            source: BackgroundSource | None = None) -> np.ndarray:
    """Controller-input views for given link poses: spheres over random backgrounds, as in the training data.

    ``cameras`` are the per-view cameras at the output size (``camera.resized(s, s)``), in VIEW_ORDER;
    ``link_poses`` (L, 4, 4) world poses of LINK_NAMES (the *target* poses); returns (V, s, s, 3) uint8.
    Used by ``genima render`` for the ``controller`` dataset and by the eval helper's ``oracle`` agent.
    Pass ``spec``/``backgrounds`` from the dataset's stored ``render`` config so test matches training.
    """
    spec = spec or SphereSpec()
    if renderer is None:
        renderer = _DEFAULT_RENDERERS.setdefault(repr(spec), make_renderer("fast", spec))
    source = source or BackgroundSource(backgrounds or BackgroundConfig())
    images = renderer.render(cameras, link_poses, gripper_open)
    return spheres_over_backgrounds(images.rgba, rng, source)
