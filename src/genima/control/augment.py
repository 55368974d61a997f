"""Image augmentations of the controller (paper appendix "Our modifications to ACT"; official settings in
official-implementation-notes.md), with torchvision transforms v2.

Each of elastic (alpha 80, sigma 10), colour jitter (0.2, 0.2, 0.1, 0.05) and random crop with 4 px padding
is applied with probability ``p`` (0.5); Gaussian noise (std 5/255) always. Every view draws its own random
parameters (the cameras are independent). Input and output: float images (V, 3, H, W) in [0, 1].

The elastic alpha and sigma are pixels at the paper's 256-px views; for other view sizes both are scaled by
``size / 256`` so the distortion is the same relative to the image (and the blur kernel fits small images).
"""

from __future__ import annotations

from typing import Any

import torch
import torch.nn.functional as F
from torchvision.transforms import v2
from torchvision.transforms.v2.functional._misc import _get_gaussian_kernel1d

from genima.control.config import AugmentConfig

#: view size (pixels) at which the elastic alpha and sigma of the config apply (the paper's views)
ELASTIC_REFERENCE_SIZE = 256


class SeparableElasticTransform(v2.ElasticTransform):
    """torchvision's ``ElasticTransform`` with the displacement fields blurred by two 1-D Gaussian passes
    instead of one 2-D convolution: the same random draws and the same result (the Gaussian is separable,
    tested), ~40x fewer operations for the 81-px kernel of sigma 10 (the loader's bottleneck at 256 px)."""

    @staticmethod
    def _blur(field: torch.Tensor, sigma: float) -> torch.Tensor:
        k = int(8 * sigma + 1)
        k += 1 - k % 2
        kernel = _get_gaussian_kernel1d(k, sigma, dtype=field.dtype, device=field.device)
        x = F.pad(field, [k // 2] * 4, mode="reflect")
        x = F.conv2d(x, kernel.view(1, 1, 1, k))
        return F.conv2d(x, kernel.view(1, 1, k, 1))

    def make_params(self, flat_inputs: list[Any]) -> dict[str, Any]:
        height, width = v2.query_size(flat_inputs)
        dx = torch.rand(1, 1, height, width) * 2 - 1
        if self.sigma[0] > 0.0:
            dx = self._blur(dx, self.sigma[0])
        dx = dx * self.alpha[0] / width
        dy = torch.rand(1, 1, height, width) * 2 - 1
        if self.sigma[1] > 0.0:
            dy = self._blur(dy, self.sigma[1])
        dy = dy * self.alpha[1] / height
        return {"displacement": torch.concat([dx, dy], 1).permute([0, 2, 3, 1])}


def build_augment(cfg: AugmentConfig, size: int) -> v2.Transform | None:
    """The per-view transform for ``size`` x ``size`` float images, or None when disabled."""
    if not cfg.enabled:
        return None
    steps: list[v2.Transform] = []
    if cfg.elastic_alpha > 0:
        scale = size / ELASTIC_REFERENCE_SIZE
        elastic = SeparableElasticTransform(alpha=cfg.elastic_alpha * scale, sigma=cfg.elastic_sigma * scale)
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
