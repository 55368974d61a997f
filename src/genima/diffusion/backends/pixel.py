"""``pixel``: a small image-to-image diffusion model trained from scratch in pixel space (ours).

For machines with no GPU and no pretrained weights (docs/decisions.md): the tiled observation
(64 px per view -> 128x128) is concatenated to the noisy sample, pixel-unshuffled by 2 (space-to-depth, so
the UNet works at 64x64 with 24 channels), and a ``UNet2DModel`` (32, 64, 128, 128), one layer per block,
attention only in the 8x8 block, predicts the *clean residual* ``(target - observation) / 2``. The loss is
weighted ``changed_pixel_weight`` times on pixels where the target differs from the observation (the spheres;
for SuSIE the moved parts), so the few sphere pixels are not drowned by the background. Cosine DDPM schedule
for training; Euler Ancestral at inference (the sample prediction is turned into an epsilon prediction so the
stock scheduler can be used unchanged). Deviation from the paper: no pretrained model and no text encoder; the
goal enters as a learned embedding per training prompt (index 0 = unknown prompt, also used for 10 % prompt
dropout so an unseen prompt still gets a sensible output).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import torch
import torch.nn.functional as F
from diffusers import DDPMScheduler, DiffusionPipeline, EulerAncestralDiscreteScheduler, UNet2DModel
from diffusers.utils.torch_utils import randn_tensor
from torch import nn

from genima.diffusion.backends.base import Batch, DiffusionBackend, ModelLoadError, compiled, load_component
from genima.diffusion.config import DiffusionConfig
from genima.fileio import read_json, write_json

PROMPTS_FILE = "prompts.json"
PROMPT_DROPOUT = 0.1


class PixelTargetPipeline(DiffusionPipeline):
    """Conditional pixel-space sampler: ``pipe(image, class_labels, num_inference_steps, generator)``."""

    def __init__(self, unet: UNet2DModel, scheduler: EulerAncestralDiscreteScheduler, unshuffle: int = 2):
        super().__init__()
        self.register_modules(unet=unet, scheduler=scheduler)
        self.register_to_config(unshuffle=unshuffle)

    def denoise(self, sample: torch.Tensor, timestep: torch.Tensor, cond: torch.Tensor,
                class_labels: torch.Tensor | None) -> torch.Tensor:
        """The clean residual predicted from a (model-scaled) noisy sample and the observation."""
        r = self.config.unshuffle
        x = F.pixel_unshuffle(torch.cat([sample, cond], dim=1), r)
        out = self.unet(x, timestep, class_labels=class_labels).sample
        return F.pixel_shuffle(out, r)

    @torch.no_grad()
    def __call__(self, image: torch.Tensor, class_labels: torch.Tensor | None = None, num_inference_steps: int = 1,
                 generator: torch.Generator | None = None) -> torch.Tensor:
        """``image`` (B,3,H,W) in [-1,1] -> targets (B,3,H,W) in [-1,1]."""
        dtype = next(self.unet.parameters()).dtype
        cond = image.to(self.unet.device, dtype)
        self.scheduler.set_timesteps(num_inference_steps, device=cond.device)
        sample = randn_tensor(cond.shape, generator=generator, device=cond.device, dtype=dtype)
        sample = sample * self.scheduler.init_noise_sigma
        for i, t in enumerate(self.scheduler.timesteps):
            sigma = self.scheduler.sigmas[i].to(cond.device)
            x0 = self.denoise(self.scheduler.scale_model_input(sample, t), t.expand(len(cond)), cond, class_labels)
            eps = (sample - x0) / sigma  # the scheduler's epsilon convention: sample = x0 + sigma * eps
            sample = self.scheduler.step(eps, t, sample, generator=generator).prev_sample
        return (cond + 2 * sample).clamp(-1, 1)


class PixelBackend(DiffusionBackend):
    name = "pixel"

    def __init__(self, unet: UNet2DModel, train_scheduler: DDPMScheduler, prompts: Sequence[str], unshuffle: int,
                 changed_pixel_weight: float, prompt_conditioning: bool, last_timestep_fraction: float = 0.0):
        super().__init__()
        self.last_timestep_fraction = last_timestep_fraction
        self.unet = unet
        self.train_scheduler = train_scheduler
        self.prompts = list(prompts)
        self.prompt_conditioning = prompt_conditioning
        self.changed_pixel_weight = changed_pixel_weight
        scheduler = EulerAncestralDiscreteScheduler.from_config(train_scheduler.config, prediction_type="epsilon",
                                                                timestep_spacing="trailing")
        self.pipeline = PixelTargetPipeline(unet=unet, scheduler=scheduler, unshuffle=unshuffle)
        self._index = {p: i + 1 for i, p in enumerate(self.prompts)}

    # --- construction ------------------------------------------------------------------------------------
    @classmethod
    def create(cls, cfg: DiffusionConfig, image_size: int, prompts: Sequence[str], work_dir: Path) -> PixelBackend:
        p = cfg.pixel
        if cfg.model_id and cfg.model_id != "tiny":  # continue from an earlier pixel model
            loaded = cls.from_pretrained(Path(cfg.model_id), cfg)
            return cls(loaded.unet, loaded.train_scheduler, prompts, p.unshuffle, p.changed_pixel_weight,
                       p.prompt_conditioning, p.last_timestep_fraction) if list(prompts) != loaded.prompts else loaded
        r = p.unshuffle
        if image_size % (r * 2 ** (len(p.channels) - 1)):
            raise ModelLoadError(f"pixel backend: image size {image_size} is not divisible by unshuffle {r} x "
                                 f"2^{len(p.channels) - 1} (the UNet's downsampling)")
        n = len(p.channels)
        unet = UNet2DModel(
            sample_size=image_size // r, in_channels=6 * r * r, out_channels=3 * r * r,
            block_out_channels=tuple(p.channels), layers_per_block=p.layers_per_block,
            down_block_types=("DownBlock2D",) * (n - 1) + ("AttnDownBlock2D",),
            up_block_types=("AttnUpBlock2D",) + ("UpBlock2D",) * (n - 1),
            norm_num_groups=min(32, p.channels[0]), attention_head_dim=32,
            num_class_embeds=len(prompts) + 1 if p.prompt_conditioning else None,
        )
        scheduler = DDPMScheduler(num_train_timesteps=1000, beta_schedule=p.noise_schedule, prediction_type="sample",
                                  clip_sample=False)
        return cls(unet, scheduler, prompts, r, p.changed_pixel_weight, p.prompt_conditioning, p.last_timestep_fraction)

    @classmethod
    def from_pretrained(cls, directory: Path, cfg: DiffusionConfig, safetensors_only: bool = True) -> PixelBackend:
        directory = Path(directory)
        unet = load_component(UNet2DModel, str(directory), "unet", use_safetensors=safetensors_only or None)
        scheduler = load_component(DDPMScheduler, str(directory), "train_scheduler")
        pipe_cfg = read_json(directory / "model_index.json")
        prompts = read_json(directory / PROMPTS_FILE)["prompts"]
        return cls(unet, scheduler, prompts, int(pipe_cfg.get("unshuffle", 2)), cfg.pixel.changed_pixel_weight,
                   unet.config.num_class_embeds is not None, cfg.pixel.last_timestep_fraction)

    def save_pretrained(self, directory: Path) -> None:
        directory = Path(directory)
        self.pipeline.save_pretrained(directory)  # model_index.json, unet/, scheduler/ (Euler Ancestral)
        self.train_scheduler.save_pretrained(directory / "train_scheduler")
        write_json(directory / PROMPTS_FILE, {"prompts": self.prompts})

    def trainable_modules(self) -> list[nn.Module]:
        return [self.unet]

    # --- training and sampling ---------------------------------------------------------------------------
    def class_labels(self, prompts: Sequence[str], dropout: float = 0.0) -> torch.Tensor | None:
        if not self.prompt_conditioning:
            return None
        labels = torch.tensor([self._index.get(p, 0) for p in prompts], device=self.unet.device)
        if dropout > 0:
            labels = torch.where(torch.rand(len(labels), device=labels.device) < dropout, 0, labels)
        return labels

    def training_timesteps(self, n: int, device: torch.device) -> torch.Tensor:
        """Uniform DDPM timesteps, a ``last_timestep_fraction`` of them replaced by the last one: the only
        timestep a 1-step sample (trailing spacing) evaluates, where the noisy input carries no information and
        the model must draw the targets from the observation alone. Uniform training spends most of its steps
        on denoising nearly clean samples, which 1-step sampling never asks for (SD-Turbo is distilled for
        the same reason; our deviation: a sampling-matched loss instead of distillation)."""
        last = self.train_scheduler.config.num_train_timesteps - 1
        t = torch.randint(0, last + 1, (n,), device=device)
        if self.last_timestep_fraction > 0:
            t = torch.where(torch.rand(n, device=device) < self.last_timestep_fraction, last, t)
        return t

    def training_loss(self, batch: Batch) -> torch.Tensor:
        cond, target = batch["observation"], batch["target"]
        x0 = (target - cond) / 2
        noise = torch.randn_like(x0)
        t = self.training_timesteps(len(x0), x0.device)
        noisy = self.train_scheduler.add_noise(x0, noise, t)
        pred = self.pipeline.denoise(noisy, t, cond, self.class_labels(batch["prompt"], PROMPT_DROPOUT))
        weight = 1 + (self.changed_pixel_weight - 1) * batch["changed"]
        return (weight * (pred.float() - x0.float()) ** 2).mean()

    @torch.no_grad()
    def sample(self, cond: torch.Tensor, prompts: Sequence[str], steps: int,
               generator: torch.Generator | None = None) -> torch.Tensor:
        return self.pipeline(cond, self.class_labels(prompts), num_inference_steps=steps, generator=generator)

    def compile(self, freezing: bool = False) -> None:  # type: ignore[override]
        self.unet = compiled(self.unet, freezing)  # type: ignore[assignment]
        self.pipeline.unet = self.unet

