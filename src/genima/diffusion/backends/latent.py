"""What the Stable Diffusion backends share: a frozen VAE and text encoder(s) from a base model, the DDPM
training noise schedule of the base model, Euler Ancestral sampling through a diffusers pipeline with guidance
0 (paper appendix), optional TAESD decoding, and where the base model is recorded.

A subclass names its pipeline class and says what is trained (:meth:`denoise` gives the prediction for noisy
latents). Prompts are encoded with the pipeline's own ``encode_prompt`` at training and at inference, so both
see identical embeddings; they are cached per prompt, as the text encoders are frozen.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any, ClassVar

import torch
import torch.nn.functional as F
from diffusers import AutoencoderTiny, DDPMScheduler, EulerAncestralDiscreteScheduler
from torch import nn

from genima.diffusion.backends.base import (
    Batch,
    DiffusionBackend,
    ModelLoadError,
    compiled,
    freeze,
    load_component,
)
from genima.diffusion.config import DEFAULT_MODEL_IDS, DEFAULT_TINY_VAE_IDS, DiffusionConfig
from genima.fileio import read_json, write_json

BACKEND_FILE = "genima_backend.json"


def resolve_model_id(backend: str, model_id: str, work_dir: Path) -> str:
    """'' -> the backend's hub default; 'tiny' -> an offline tiny model built under ``work_dir``."""
    if model_id == "tiny":
        from genima.diffusion.tiny import build_tiny

        return str(build_tiny(backend, Path(work_dir) / "tiny-base" / backend).resolve())
    return model_id or DEFAULT_MODEL_IDS[backend]


def _record_path(model_id: str, directory: Path) -> str:
    """Local base models are recorded relative to the saved folder (checkpoints can move with them)."""
    p = Path(model_id).expanduser()
    return os.path.relpath(p.resolve(), Path(directory).resolve()) if p.exists() else model_id


def _resolve_recorded(recorded: str, directory: Path) -> str:
    p = Path(directory) / recorded
    return str(p.resolve()) if not Path(recorded).is_absolute() and p.exists() else recorded


class LatentBackend(DiffusionBackend):
    """Base of the ``sd-turbo``, ``sdxl-turbo`` and ``instruct-pix2pix`` backends."""

    base_pipeline_cls: ClassVar[Any]  # loads the base model folder / hub id

    def __init__(self, pipe: Any, base_model: str, trainable: nn.Module, cfg: DiffusionConfig):
        super().__init__()
        self.pipe = pipe
        self.base_model = base_model
        self.trainable = trainable
        self.vae, self.unet = pipe.vae, pipe.unet
        self.text_encoders = nn.ModuleList([m for m in (pipe.text_encoder, getattr(pipe, "text_encoder_2", None))
                                            if m is not None])
        freeze(self.vae, self.text_encoders)
        self.noise_scheduler = DDPMScheduler.from_config(pipe.scheduler.config)
        pipe.scheduler = EulerAncestralDiscreteScheduler.from_config(pipe.scheduler.config)
        pipe.set_progress_bar_config(disable=True)
        self.decoder: nn.Module | None = None  # tiny VAE
        self._prompt_cache: dict[str, tuple[torch.Tensor, ...]] = {}
        if cfg.gradient_checkpointing:
            for m in {id(x): x for x in (self.trainable, self.unet)}.values():
                m.enable_gradient_checkpointing()

    # --- construction ------------------------------------------------------------------------------------
    @classmethod
    def load_base(cls, model_id: str) -> Any:
        kwargs: dict[str, Any] = {}
        if "safety_checker" in cls.base_pipeline_cls.__init__.__code__.co_varnames:
            kwargs = {"safety_checker": None, "requires_safety_checker": False}
        try:
            return load_component(cls.base_pipeline_cls, model_id, **kwargs)
        except (TypeError, KeyError, AttributeError) as exc:
            raise ModelLoadError(f"'{model_id}' is not a {cls.base_pipeline_cls.__name__} folder ({exc})") from None

    def save_pretrained(self, directory: Path) -> None:
        directory = Path(directory)
        self.save_trained(directory)
        write_json(directory / BACKEND_FILE, {"backend": self.name, "base_model": _record_path(self.base_model,
                                                                                                 directory)})

    def save_trained(self, directory: Path) -> None:
        raise NotImplementedError

    @staticmethod
    def recorded_base(directory: Path) -> str:
        path = Path(directory) / BACKEND_FILE
        if not path.is_file():
            raise ModelLoadError(f"{directory}: no {BACKEND_FILE} (not a saved genima diffusion backend)")
        return _resolve_recorded(read_json(path)["base_model"], Path(directory))

    def trainable_modules(self) -> list[nn.Module]:
        return [self.trainable]

    # --- conditioning ------------------------------------------------------------------------------------
    def encode_prompts(self, prompts: Sequence[str]) -> tuple[torch.Tensor, ...]:
        """Per-prompt embeddings from the pipeline's ``encode_prompt`` (cached), stacked for the batch."""
        missing = [p for p in dict.fromkeys(prompts) if p not in self._prompt_cache]
        if missing:
            with torch.no_grad():
                out = self.pipe.encode_prompt(missing, device=self.unet.device, num_images_per_prompt=1,
                                              do_classifier_free_guidance=False)
            tensors = [t for t in (out if isinstance(out, tuple) else (out,)) if t is not None]
            for i, p in enumerate(missing):
                self._prompt_cache[p] = tuple(t[i].detach() for t in tensors)
        parts = zip(*(self._prompt_cache[p] for p in prompts), strict=True)
        return tuple(torch.stack(list(x)).to(self.unet.device) for x in parts)

    def added_cond_kwargs(self, prompts: Sequence[str], embeds: tuple[torch.Tensor, ...], size: tuple[int, int]
                          ) -> dict[str, Any] | None:
        return None

    # --- training ----------------------------------------------------------------------------------------
    @torch.no_grad()
    def encode_images(self, images: torch.Tensor) -> torch.Tensor:
        return self.vae.encode(images.to(self.vae.dtype)).latent_dist.sample() * self.vae.config.scaling_factor

    def denoise(self, noisy: torch.Tensor, t: torch.Tensor, batch: Batch, embeds: tuple[torch.Tensor, ...],
                added: dict[str, Any] | None) -> torch.Tensor:
        raise NotImplementedError

    def training_loss(self, batch: Batch) -> torch.Tensor:
        latents = self.encode_images(batch["target"])
        noise = torch.randn_like(latents)
        t = torch.randint(0, self.noise_scheduler.config.num_train_timesteps, (len(latents),), device=latents.device)
        noisy = self.noise_scheduler.add_noise(latents, noise, t)
        embeds = self.encode_prompts(batch["prompt"])
        added = self.added_cond_kwargs(batch["prompt"], embeds, tuple(batch["target"].shape[-2:]))
        pred = self.denoise(noisy, t, batch, embeds, added)
        kind = self.noise_scheduler.config.prediction_type
        target = noise if kind == "epsilon" else self.noise_scheduler.get_velocity(latents, noise, t)
        return F.mse_loss(pred.float(), target.float())

    # --- inference ---------------------------------------------------------------------------------------
    def pipeline_inputs(self, cond: torch.Tensor) -> dict[str, Any]:
        raise NotImplementedError

    @torch.no_grad()
    def sample(self, cond: torch.Tensor, prompts: Sequence[str], steps: int,
               generator: torch.Generator | None = None) -> torch.Tensor:
        h, w = cond.shape[-2:]
        latents = self.pipe(prompt=list(prompts), num_inference_steps=steps, guidance_scale=0.0, generator=generator,
                            output_type="latent", **self.pipeline_inputs(cond), height=h, width=w).images
        return self.decode(latents)

    @torch.no_grad()
    def decode(self, latents: torch.Tensor) -> torch.Tensor:
        """Latents (scaled space) -> images in [-1, 1], with the tiny VAE decoder when one is set."""
        if self.decoder is not None:
            images = self.decoder.decode(latents.to(self.decoder.dtype)).sample
        else:
            images = self.vae.decode(latents.to(self.vae.dtype) / self.vae.config.scaling_factor).sample
        return images.float().clamp(-1, 1)

    def set_tiny_vae(self, model_id: str, work_dir: Path | None = None) -> None:
        if model_id == "tiny":
            from genima.diffusion.tiny import build_tiny

            model_id = str(build_tiny("taesd", Path(work_dir or ".") / "tiny-base" / "taesd"))
        elif model_id == "default":
            model_id = DEFAULT_TINY_VAE_IDS[self.name]
        self.decoder = load_component(AutoencoderTiny, model_id).to(self.unet.device)
        freeze(self.decoder)

    def channels_last(self) -> None:
        for module in (self.pipe.unet, getattr(self.pipe, "controlnet", None)):
            if module is not None:
                module.to(memory_format=torch.channels_last)

    def compile(self, freezing: bool = False) -> None:  # type: ignore[override]
        self.pipe.unet = compiled(self.pipe.unet, freezing)
        if getattr(self.pipe, "controlnet", None) is not None:
            self.pipe.controlnet = compiled(self.pipe.controlnet, freezing)


def check_size(pipe: Any, image_size: int, backend: str) -> None:
    """The tiled image must fit the VAE factor times the UNet's downsampling."""
    factor = 2 ** (len(pipe.vae.config.block_out_channels) - 1) * 2 ** (len(pipe.unet.config.block_out_channels) - 1)
    if image_size % factor:
        raise ModelLoadError(f"{backend}: the tiled image size {image_size} must be a multiple of {factor} (VAE "
                             "factor x UNet downsampling); change render.view_size")
