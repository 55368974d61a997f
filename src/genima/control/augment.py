"""Image augmentations of the controller (paper appendix "Our modifications to ACT"; official settings in
official-implementation-notes.md), with torchvision transforms v2.

Each of elastic (alpha 80, sigma 10), colour jitter (0.2, 0.2, 0.1, 0.05) and random crop with 4 px padding
is applied with probability ``p`` (0.5); Gaussian noise (std 5/255) always. Every view draws its own random
parameters (the cameras are independent). Input and output: float images (V, 3, H, W) in [0, 1].

The elastic alpha and sigma and the crop padding are pixels at the paper's 256-px views. Other view sizes get
the same distortion *relative to the image* (:func:`geometry_at`): the crop padding and the elastic sigma scale
with ``size / 256``, the elastic alpha with its square (a displacement in pixels is proportional to
``alpha / sigma``). Keeping them in pixels would shift 64-px spheres four times as far relative to the image
(a 4-px crop is ±6 % of a 64-px view, several centimetres at the target), which the controller must read.
"""

from __future__ import annotations

from typing import Any

import torch
import torch.nn.functional as F
from torchvision.transforms import v2
from torchvision.transforms.v2.functional._misc import _get_gaussian_kernel1d

from genima.control.config import AugmentConfig

#: view size (pixels) at which the config's elastic alpha and sigma and crop padding apply (the paper's views)
REFERENCE_SIZE = 256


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


def geometry_at(cfg: AugmentConfig, size: int) -> tuple[float, float, int]:
    """(elastic alpha, elastic sigma, crop padding) for ``size``-px views: the config's 256-px values scaled so
    that the distortion is the same fraction of the image (module docstring)."""
    scale = size / REFERENCE_SIZE
    return cfg.elastic_alpha * scale**2, cfg.elastic_sigma * scale, round(cfg.crop_padding * scale)


def build_augment(cfg: AugmentConfig, size: int) -> v2.Transform | None:
    """The per-view transform for ``size`` x ``size`` float images, or None when disabled."""
    if not cfg.enabled:
        return None
    alpha, sigma, padding = geometry_at(cfg, size)
    steps: list[v2.Transform] = []
    if alpha > 0:
        steps.append(v2.RandomApply([SeparableElasticTransform(alpha=alpha, sigma=sigma)], p=cfg.p))
    if any((cfg.brightness, cfg.contrast, cfg.saturation, cfg.hue)):
        steps.append(v2.RandomApply([v2.ColorJitter(cfg.brightness, cfg.contrast, cfg.saturation, cfg.hue)], p=cfg.p))
    if padding > 0:
        steps.append(v2.RandomApply([v2.RandomCrop(size, padding=padding)], p=cfg.p))
    if cfg.noise_std > 0:
        steps.append(v2.GaussianNoise(mean=0.0, sigma=cfg.noise_std, clip=True))
    return v2.Compose(steps)


def augment_views(views: torch.Tensor, transform: v2.Transform | None) -> torch.Tensor:
    """Apply ``transform`` to each view of (V, 3, H, W) with independent randomness."""
    if transform is None:
        return views
    return torch.stack([transform(view) for view in views])
