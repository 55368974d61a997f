"""The interface every diffusion backend implements, and helpers they share.

A backend is an ``nn.Module`` that owns its diffusers models and schedulers. The LightningModule
(:mod:`genima.diffusion.module`) only calls this interface, so swapping ``diffusion.backend`` swaps the
whole model family and nothing else:

* ``create(cfg, image_size, prompts, work_dir)`` builds it for training from ``cfg.model_id``,
* ``training_loss(batch)`` is one denoising loss on a batch of (conditioning, target) images,
* ``sample(cond, prompts, steps, generator)`` draws targets (Euler Ancestral, guidance 0, paper appendix),
* ``save_pretrained(dir)`` / ``from_pretrained(dir, cfg)`` write and read the trained part in diffusers form
  (safetensors weights, JSON configs: reading a saved backend unpickles nothing).

Images cross this interface as float tensors (B, 3, H, W) in [-1, 1].
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from pathlib import Path
from typing import Any, ClassVar

import torch
from torch import nn

from genima.diffusion.config import DiffusionConfig
from genima.errors import GenimaError


class ModelLoadError(GenimaError):
    """A model id that is neither a loadable hub id nor a diffusers folder of the expected kind."""


Batch = dict[str, Any]


class DiffusionBackend(nn.Module, ABC):
    """One image-to-image diffusion model family behind a small interface."""

    name: ClassVar[str]

    @classmethod
    @abstractmethod
    def create(cls, cfg: DiffusionConfig, image_size: int, prompts: Sequence[str], work_dir: Path) -> DiffusionBackend:
        """Build for training: load the base model named by ``cfg.model_id`` (or build it from scratch)."""

    @classmethod
    @abstractmethod
    def from_pretrained(cls, directory: Path, cfg: DiffusionConfig, safetensors_only: bool = True) -> DiffusionBackend:
        """Load what :meth:`save_pretrained` wrote (plus the frozen base model it refers to).

        ``safetensors_only``: refuse trained weights in another format (diffusers' pickle-based ``.bin``,
        which it reads with ``weights_only=True``); :meth:`save_pretrained` writes safetensors."""

    @abstractmethod
    def save_pretrained(self, directory: Path) -> None:
        """Write the trained weights in diffusers ``save_pretrained`` form into ``directory``."""

    @abstractmethod
    def trainable_modules(self) -> list[nn.Module]:
        """The modules whose parameters the optimizer and EMA see (frozen parts excluded)."""

    @abstractmethod
    def training_loss(self, batch: Batch) -> torch.Tensor:
        """Scalar loss of one batch: ``observation``/``target`` (B,3,H,W) in [-1,1], ``prompt`` list of str,
        ``changed`` (B,1,H,W) float mask of pixels where the target differs from the observation."""

    @abstractmethod
    def sample(self, cond: torch.Tensor, prompts: Sequence[str], steps: int,
               generator: torch.Generator | None = None) -> torch.Tensor:
        """Generate targets for conditioning images ``cond`` (B,3,H,W) in [-1,1]; returns the same shape."""

    # --- optional inference speed-ups -------------------------------------------------------------------
    def set_tiny_vae(self, model_id: str, work_dir: Path | None = None) -> None:
        """Decode with a TAESD-architecture tiny VAE (latent backends only)."""
        raise GenimaError(f"backend '{self.name}' has no VAE; diffusion.tiny_vae must be ''")

    def channels_last(self) -> None:
        """Put the denoiser(s) used at inference in ``channels_last`` memory format."""
        for module in self.trainable_modules():
            module.to(memory_format=torch.channels_last)

    def compile(self, freezing: bool = False) -> None:  # type: ignore[override]
        """``torch.compile`` the denoiser(s) used at inference; ``freezing``: inductor's inference-only
        freezing (weights folded in as constants and prepacked for oneDNN; docs/benchmarks.md "pixel")."""

    def trainable_parameters(self) -> list[nn.Parameter]:
        return [p for m in self.trainable_modules() for p in m.parameters() if p.requires_grad]


def compiled(module: nn.Module, freezing: bool = False) -> nn.Module:
    """``torch.compile(module)``, with inductor's weight freezing for inference when ``freezing``."""
    return torch.compile(module, options={"freezing": True} if freezing else None)  # type: ignore[return-value]


def freeze(*modules: nn.Module) -> None:
    for m in modules:
        m.requires_grad_(False)
        m.eval()


def is_local(model_id: str) -> bool:
    return Path(model_id).expanduser().exists()


def load_component(cls: Any, model_id: str, subfolder: str | None = None, **kwargs: Any) -> Any:
    """``cls.from_pretrained(model_id, subfolder=...)`` with a clear error for a missing or wrong model."""
    where = f"{model_id}/{subfolder}" if subfolder else model_id
    if subfolder and is_local(model_id) and not (Path(model_id).expanduser() / subfolder).is_dir():
        raise ModelLoadError(f"model '{model_id}': no '{subfolder}' folder (expected a diffusers model folder; "
                             "build an offline one with diffusion.model_id=tiny)")
    try:
        if subfolder:
            return cls.from_pretrained(str(Path(model_id).expanduser()) if is_local(model_id) else model_id,
                                       subfolder=subfolder, **kwargs)
        return cls.from_pretrained(str(Path(model_id).expanduser()) if is_local(model_id) else model_id, **kwargs)
    except (OSError, ValueError) as exc:
        raise ModelLoadError(
            f"cannot load {cls.__name__} from '{where}': {str(exc).splitlines()[0]} (a hub id needs network access "
            "or the Hugging Face cache; offline, use a local diffusers folder or diffusion.model_id=tiny)"
        ) from None


def to_unit(images: torch.Tensor) -> torch.Tensor:
    """[-1, 1] -> [0, 1]."""
    return (images.clamp(-1, 1) + 1) / 2


def from_unit(images: torch.Tensor) -> torch.Tensor:
    """[0, 1] -> [-1, 1]."""
    return images * 2 - 1
