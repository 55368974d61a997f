"""Image augmentations of the controller (paper appendix "Our modifications to ACT"; official settings in
official-implementation-notes.md), with torchvision transforms v2.

Each of elastic (alpha 80, sigma 10), colour jitter (0.2, 0.2, 0.1, 0.05) and random crop with 4 px padding
is applied with probability ``p`` (0.5); Gaussian noise (std 5/255) always. Every view draws its own random
parameters (the cameras are independent). Input and output: float images (V, 3, H, W) in [0, 1].

The elastic alpha and sigma are pixels at the paper's 256-px views; for other view sizes both are scaled by
``size / 256`` so the distortion is the same relative to the image (and the blur kernel fits small images).
"""

from __future__ import annotations

import torch
from torchvision.transforms import v2

from genima.control.config import AugmentConfig

#: view size (pixels) at which the elastic alpha and sigma of the config apply (the paper's views)
ELASTIC_REFERENCE_SIZE = 256


def build_augment(cfg: AugmentConfig, size: int) -> v2.Transform | None:
    """The per-view transform for ``size`` x ``size`` float images, or None when disabled."""
    if not cfg.enabled:
        return None
    steps: list[v2.Transform] = []
    if cfg.elastic_alpha > 0:
        scale = size / ELASTIC_REFERENCE_SIZE
        elastic = v2.ElasticTransform(alpha=cfg.elastic_alpha * scale, sigma=cfg.elastic_sigma * scale)
        steps.append(v2.RandomApply([elastic], p=cfg.p))
    if any((cfg.brightness, cfg.contrast, cfg.saturation, cfg.hue)):
        steps.append(v2.RandomApply([v2.ColorJitter(cfg.brightness, cfg.contrast, cfg.saturation, cfg.hue)], p=cfg.p))
    if cfg.crop_padding > 0:
        steps.append(v2.RandomApply([v2.RandomCrop(size, padding=cfg.crop_padding)], p=cfg.p))
    if cfg.noise_std > 0:
        steps.append(v2.GaussianNoise(mean=0.0, sigma=cfg.noise_std, clip=True))
    return v2.Compose(steps)


def augment_views(views: torch.Tensor, transform: v2.Transform | None) -> torch.Tensor:
    """Apply ``transform`` to each view of (V, 3, H, W) with independent randomness."""
    if transform is None:
        return views
    return torch.stack([transform(view) for view in views])
