"""Sphere spec and the configs of `genima render` / `genima render preview`."""

from __future__ import annotations

from dataclasses import dataclass, field

from genima.cfg import choice, subset, value
from genima.constants import LINK_NAMES


@dataclass
class SphereSpec:
    """Target spheres (paper §2.1): links, colours, stripes and radii per view."""

    links: list[str] = subset(list(LINK_NAMES), *LINK_NAMES)
    stripes: bool = True
    radius_m: dict[str, float] = field(
        default_factory=lambda: {"wrist": 0.03, "front": 0.08, "right_shoulder": 0.065, "left_shoulder": 0.065}
    )


@dataclass
class RenderConfig:
    """``genima render``: diffusion pairs and controller samples from demonstrations."""

    demos: str = "outputs/demos/train"
    out_dir: str = "outputs/targets"
    K: int = value(20, ge=1, help="targets are drawn for step min(t+K, T-1)")
    view_size: int = value(64, ge=16, help="pixels per view in the outputs (paper: 256)")
    renderer: str = choice("fast", "fast", "pyrender")
    workers: int = value(2, ge=1)
    seed: int = 0
    spheres: SphereSpec = field(default_factory=SphereSpec)


@dataclass
class RenderPreviewConfig:
    demos: str = "outputs/demos/train"
    out: str = "render_preview.png"
    episode: int = 0
    step: int = 0
    view_size: int = 256
    spheres: SphereSpec = field(default_factory=SphereSpec)
