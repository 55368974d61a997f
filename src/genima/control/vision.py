"""Image encoder shared by ACT and Diffusion Policy: ResNet-18 with FiLM language conditioning.

Paper §2.2 / MT-ACT: an ImageNet ResNet-18 per view (one set of weights for all views, so the views of a
batch go through the backbone in one call), frozen batch norm, and FiLM (Perez et al. 2018) after ResNet
layers 2, 3 and 4: ``x <- (1 + gamma(lang)) * x + beta(lang)`` per channel.

The network is torchvision's ResNet-18 layout built from torchvision's ``BasicBlock`` with the same module
names, so ImageNet weights load into it unchanged; ``width`` < 64 shrinks every stage for the CPU profile
(random initialisation only). Frozen batch norm with random statistics would be an identity, so from random
initialisation the default norm is group norm (as Diffusion Policy does).
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import nn
from torchvision.models.resnet import BasicBlock
from torchvision.ops import FrozenBatchNorm2d

from genima.errors import GenimaError

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)
FILM_LAYERS = ("layer2", "layer3", "layer4")


class BackboneError(GenimaError):
    pass


def _norm_layer(norm: str) -> Callable[[int], nn.Module]:
    if norm == "frozen_bn":
        return FrozenBatchNorm2d
    if norm == "group_norm":
        return lambda c: nn.GroupNorm(max(1, c // 16), c)
    raise ValueError(f"unknown norm {norm!r}")


class FiLM(nn.Module):
    """Feature-wise affine modulation ``(1 + gamma) * x + beta`` from a conditioning vector."""

    def __init__(self, cond_dim: int, channels: int):
        super().__init__()
        self.proj = nn.Linear(cond_dim, 2 * channels)

    def forward(self, x: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        gamma, beta = self.proj(cond).to(x.dtype)[:, :, None, None].chunk(2, dim=1)
        return (1 + gamma) * x + beta


class FilmResNet18(nn.Module):
    """ResNet-18 trunk (no pooling/fc) with FiLM after layers 2-4.

    ``forward(images (N, 3, H, W) float in [0, 1], cond (N, cond_dim)) -> (N, 8*width, H/32, W/32)``
    (``H/16, W/16`` with ``last_stride=1``; the weights' shapes do not depend on it).
    """

    def __init__(self, cond_dim: int, width: int = 64, pretrained: bool = False, norm: str = "auto",
                 last_stride: int = 2):
        super().__init__()
        if norm == "auto":
            norm = "frozen_bn" if pretrained else "group_norm"
        if pretrained and width != 64:
            raise BackboneError(f"controller.vision.width={width}: ImageNet weights exist only for width 64")
        norm_layer = _norm_layer(norm)
        self.out_channels = 8 * width
        self.conv1 = nn.Conv2d(3, width, kernel_size=7, stride=2, padding=3, bias=False)
        self.bn1 = norm_layer(width)
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(kernel_size=3, stride=2, padding=1)
        inplanes = width
        for i, (mult, stride) in enumerate(((1, 1), (2, 2), (4, 2), (8, last_stride)), start=1):
            planes = width * mult
            downsample = None
            if stride != 1 or inplanes != planes:
                downsample = nn.Sequential(nn.Conv2d(inplanes, planes, 1, stride=stride, bias=False),
                                           norm_layer(planes))
            blocks = [BasicBlock(inplanes, planes, stride, downsample, norm_layer=norm_layer),
                      BasicBlock(planes, planes, norm_layer=norm_layer)]
            setattr(self, f"layer{i}", nn.Sequential(*blocks))
            inplanes = planes
        self.film = nn.ModuleDict({name: FiLM(cond_dim, width * m) for name, m in zip(FILM_LAYERS, (2, 4, 8),
                                                                                       strict=True)})
        self.register_buffer("mean", torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(IMAGENET_STD).view(1, 3, 1, 1), persistent=False)
        if pretrained:
            self._load_imagenet()
        else:
            for m in self.modules():
                if isinstance(m, nn.Conv2d):
                    nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")

    def _load_imagenet(self) -> None:
        from torchvision.models import ResNet18_Weights

        try:
            state = ResNet18_Weights.IMAGENET1K_V1.get_state_dict(progress=False)
        except Exception as exc:  # network errors come in many types
            raise BackboneError(
                f"controller.vision.pretrained_backbone=true: cannot get the ImageNet ResNet-18 weights ({exc}); "
                "put resnet18-f37072fd.pth into $TORCH_HOME/hub/checkpoints or set pretrained_backbone=false"
            ) from None
        state = {k: v for k, v in state.items() if not k.startswith("fc.")}
        missing, unexpected = self.load_state_dict(state, strict=False)
        missing = [k for k in missing if not k.startswith("film.")]
        if missing or unexpected:
            raise BackboneError(f"ImageNet ResNet-18 weights do not fit: missing {missing}, unexpected {unexpected}")

    def features(self, images: torch.Tensor, cond: torch.Tensor) -> dict[str, torch.Tensor]:
        """Every stage's output, ``{"layer1": (N, width, H/4, W/4), ..., "layer4": ...}`` (FiLM applied)."""
        x = (images - self.mean.to(images.dtype)) / self.std.to(images.dtype)
        x = self.maxpool(self.relu(self.bn1(self.conv1(x))))
        out = {"layer1": self.layer1(x)}
        x = out["layer1"]
        for name in FILM_LAYERS:
            x = out[name] = self.film[name](getattr(self, name)(x), cond)
        return out

    def forward(self, images: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        return self.features(images, cond)["layer4"]

    def stage_channels(self, layer: str) -> int:
        return {"layer1": 1, "layer2": 2, "layer3": 4, "layer4": 8}[layer] * self.conv1.out_channels


class MultiViewEncoder(nn.Module):
    """All views of a batch through one backbone call: ``(B, V, 3, H, W), (B, D) -> (B, V, C, h, w)``."""

    def __init__(self, cond_dim: int, width: int = 64, pretrained: bool = False, norm: str = "auto",
                 last_stride: int = 2):
        super().__init__()
        self.backbone = FilmResNet18(cond_dim, width=width, pretrained=pretrained, norm=norm, last_stride=last_stride)
        self.out_channels = self.backbone.out_channels
        #: False runs one backbone call per view (the original ACT's loop over cameras; kept for the benchmark)
        self.batch_views = True

    def features(self, views: torch.Tensor, cond: torch.Tensor,
                 layers: tuple[str, ...] = ("layer4",)) -> dict[str, torch.Tensor]:
        """``{layer: (B, V, C, h, w)}`` for the ResNet stages asked for."""
        B, V = views.shape[:2]
        channels_last = self.backbone.conv1.weight.is_contiguous(memory_format=torch.channels_last)
        fmt = torch.channels_last if channels_last else torch.contiguous_format
        if not self.batch_views:
            per_view = [self.backbone.features(views[:, v].contiguous(memory_format=fmt), cond) for v in range(V)]
            return {name: torch.stack([f[name] for f in per_view], 1) for name in layers}
        flat = views.flatten(0, 1).contiguous(memory_format=fmt)
        feats = self.backbone.features(flat, cond.repeat_interleave(V, dim=0))
        return {name: feats[name].reshape(B, V, *feats[name].shape[1:]) for name in layers}

    def forward(self, views: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        return self.features(views, cond)["layer4"]


class SpatialSoftmax(nn.Module):
    """Expected image coordinates of each channel's softmax over positions (Levine et al. 2016):
    ``(N, C, h, w) -> (N, C, 2)`` with x, y in [-1, 1]; a learned temperature sharpens the softmax."""

    def __init__(self) -> None:
        super().__init__()
        self.log_temperature = nn.Parameter(torch.zeros(()))

    def forward(self, feats: torch.Tensor) -> torch.Tensor:
        h, w = feats.shape[-2:]
        attn = torch.softmax(feats.flatten(2).float() / self.log_temperature.exp(), dim=-1)  # (N, C, h*w)
        ys, xs = torch.meshgrid(torch.linspace(-1, 1, h, device=feats.device),
                                torch.linspace(-1, 1, w, device=feats.device), indexing="ij")
        grid = torch.stack([xs.reshape(-1), ys.reshape(-1)], dim=-1)  # (h*w, 2)
        return (attn @ grid).to(feats.dtype)
