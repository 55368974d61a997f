"""One interface for the sphere renderers: cameras + link poses + gripper state in, RGBA/mask/depth out.

The renderer knows nothing of MuJoCo: it takes :class:`~genima.camera.Camera` contracts (OpenCV convention)
and 4x4 world poses of :data:`~genima.constants.LINK_NAMES`. Spheres depth-test only against each other;
compositing over a scene or background is :mod:`genima.targets.compose`'s job.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from genima.camera import Camera
from genima.targets.config import SphereSpec


@dataclass
class Frame:
    """One frame to draw: the cameras (one per view, possibly moving), link world poses (L, 4, 4), gripper."""

    cameras: Sequence[Camera]
    link_poses: np.ndarray
    gripper_open: bool


@dataclass
class SphereImages:
    """Rendered spheres of one frame, per view (all views share one size).

    ``rgba`` (V, H, W, 4) uint8 has *premultiplied* colour (anti-aliased edges fade to black) and coverage in
    alpha, so compositing is ``rgb + (1 - alpha) * background``. ``mask`` (V, H, W) bool = a sphere covers
    the pixel centre; ``depth`` (V, H, W) float32 = camera z (m) of the nearest sphere there, 0 elsewhere.
    """

    rgba: np.ndarray
    mask: np.ndarray
    depth: np.ndarray


class SphereRenderer:
    """Draws target spheres; subclasses implement :meth:`render_frames` (batched) or :meth:`render`."""

    name: str = "base"

    def __init__(self, spec: SphereSpec):
        self.spec = spec

    def render(self, cameras: Sequence[Camera], link_poses: np.ndarray, gripper_open: bool) -> SphereImages:
        """Spheres of one frame in each camera."""
        return self.render_frames([Frame(cameras, link_poses, gripper_open)])[0]

    def render_frames(self, frames: Sequence[Frame]) -> list[SphereImages]:
        """Many frames at once (the fast renderer batches them; the default loops)."""
        return [self.render(f.cameras, f.link_poses, f.gripper_open) for f in frames]

    def close(self) -> None:
        """Release resources (GL contexts)."""

    def __enter__(self) -> SphereRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def check_same_size(cameras: Sequence[Camera]) -> tuple[int, int]:
    sizes = {(c.width, c.height) for c in cameras}
    if len(sizes) != 1:
        raise ValueError(f"all views of a frame must have one size, got {sorted(sizes)}")
    return sizes.pop()


def make_renderer(name: str, spec: SphereSpec) -> SphereRenderer:
    """``"fast"`` (analytic, numpy; the default) or ``"pyrender"`` (OpenGL via EGL)."""
    if name == "fast":
        from genima.targets.fast_renderer import FastSphereRenderer

        return FastSphereRenderer(spec)
    if name == "pyrender":
        from genima.targets.pyrender_renderer import PyrenderSphereRenderer

        return PyrenderSphereRenderer(spec)
    raise ValueError(f"unknown sphere renderer {name!r}; use 'fast' or 'pyrender'")
