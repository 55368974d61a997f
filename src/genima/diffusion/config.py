"""Diffusion-agent configs (pixel, SD-Turbo, SDXL-Turbo, InstructPix2Pix, SuSIE) and `genima train diffusion`.

Settings that differ between the from-scratch ``pixel`` backend and the fine-tuned Stable Diffusion backends
(learning rate, warm-up, colour jitter, sampling steps) default to ``None`` = "the backend's default"
(:data:`BACKEND_DEFAULTS`); the resolved values are stored in every checkpoint. The SD defaults are the paper's
(appendix, diffusion-agent hyper-parameter table); the pixel defaults are the recipe measured on these CPUs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from genima.config import choice, value
from genima.training.config import TrainerConfig

BACKENDS: tuple[str, ...] = ("pixel", "sd-turbo", "sdxl-turbo", "instruct-pix2pix")

#: Hub ids used when ``model_id`` is empty. ``tiny`` (any backend) builds a small random model offline.
DEFAULT_MODEL_IDS: dict[str, str] = {
    "pixel": "",  # trained from scratch
    "sd-turbo": "stabilityai/sd-turbo",
    "sdxl-turbo": "stabilityai/sdxl-turbo",
    "instruct-pix2pix": "timbrooks/instruct-pix2pix",
}

#: Tiny-VAE (TAESD architecture) decoders matching each latent backend.
DEFAULT_TINY_VAE_IDS: dict[str, str] = {
    "sd-turbo": "madebyollin/taesd",
    "sdxl-turbo": "madebyollin/taesdxl",
    "instruct-pix2pix": "madebyollin/taesd",
}

_SD = {"lr": 1e-5, "warmup_steps": 500, "color_jitter": [0.2, 0.2, 0.1, 0.05], "crop_padding": 4,
       "steps": 10, "lr_schedule": "constant"}
BACKEND_DEFAULTS: dict[str, dict[str, Any]] = {
    # Measured recipe (docs/decisions.md): AdamW 4e-4, no augmentation, 1 sampling step is as good as 10.
    "pixel": {"lr": 4e-4, "warmup_steps": 50, "color_jitter": [0.0, 0.0, 0.0, 0.0], "crop_padding": 0,
              "steps": 1, "lr_schedule": "constant"},
    "sd-turbo": _SD,
    "sdxl-turbo": _SD,
    "instruct-pix2pix": _SD,
}


@dataclass
class PixelConfig:
    """The from-scratch pixel-space model (ours; docs/decisions.md)."""

    channels: list[int] = value([32, 64, 128, 128], help="UNet2DModel block_out_channels; attention in the last")
    layers_per_block: int = value(1, ge=1)
    unshuffle: int = value(2, ge=1, help="pixel-unshuffle factor before the UNet (space-to-depth)")
    noise_schedule: str = choice("squaredcos_cap_v2", "squaredcos_cap_v2", "linear", "scaled_linear")
    changed_pixel_weight: float = value(11.0, ge=1.0, help="loss weight of pixels where target != observation")
    last_timestep_fraction: float = value(0.0, ge=0.0, le=1.0,
                                          help="share of training samples at the last timestep, where a 1-step "
                                               "sample starts (0: uniform timesteps, plain DDPM)")
    prompt_conditioning: bool = True  # learned embedding per training prompt, added to the time embedding


@dataclass
class LoraConfig:
    """peft LoRA adapters on the attention projections, where a backend trains the UNet (instruct-pix2pix)."""

    rank: int = value(0, ge=0, help="0 = full fine-tuning")
    alpha: float = value(0.0, ge=0.0, help="0 = same as rank")
    target_modules: list[str] = value(["to_q", "to_k", "to_v", "to_out.0"])


@dataclass
class DiffusionConfig:
    """What the diffusion agent is; stored inside every checkpoint and used again at inference."""

    backend: str = choice("pixel", *BACKENDS)
    target: str = choice("spheres", "spheres", "susie", help="susie: the future observation instead of spheres")
    model_id: str = ""  # hub id or local diffusers folder; empty: the backend's default; "tiny": built offline
    steps: int | None = value(None, help="sampling steps (Euler Ancestral); None: pixel 1, SD backends 10")
    tiny_vae: str = value("", help="'' off; 'default' = TAESD for the backend; a hub id, local folder, or 'tiny'")
    compile: bool = False  # torch.compile the denoiser at inference
    gradient_checkpointing: bool = False
    pixel: PixelConfig = field(default_factory=PixelConfig)
    lora: LoraConfig = field(default_factory=LoraConfig)


@dataclass
class OptimConfig:
    """AdamW with linear warm-up (paper: lr 1e-5, weight decay 1e-2, constant after 500 warm-up steps)."""

    lr: float | None = value(None, help="None: backend default (pixel 4e-4, SD backends 1e-5)")
    weight_decay: float = value(1e-2, ge=0.0)
    betas: list[float] = value([0.9, 0.999])
    warmup_steps: int | None = value(None, help="None: backend default (pixel 50, SD backends 500)")
    lr_schedule: str | None = value(None, help="constant | cosine; None: backend default (constant)")
    ema: bool = True
    ema_decay: float = value(0.999, ge=0.0, le=1.0)


@dataclass
class AugmentConfig:
    """Paper: colour jitter (0.2, 0.2, 0.1, 0.05) on the conditioning image only, the same crop on both."""

    color_jitter: list[float] | None = value(None, help="brightness, contrast, saturation, hue; None: backend default")
    crop_padding: int | None = value(None, help="pixels of edge padding for the shared random crop; None: default")


@dataclass
class ValidationConfig:
    """Held-out episodes (the last ``episodes_per_task`` of each task, by index) and the target-accuracy check."""

    episodes_per_task: int = value(2, ge=0)
    max_frames: int = value(32, ge=1, help="held-out frames generated for the target-accuracy metric")
    images: int = value(4, ge=0, help="validation images written as PNG and logged to the tracker")
    seed: int = 0


@dataclass
class StillFramesConfig:
    """Frames where the robot stands still (docs/decisions.md, "Diffusion agent"): their observations look the
    same while their targets K steps ahead move on, so a 1-step model draws the targets' blurred mean there."""

    drop: bool = value(False, help="train on the last frame of each run of still frames only")
    max_changed_pixels: int = value(16, ge=0, help="a frame is still when its observation and the next one's "
                                                   "differ in at most this many pixels")


@dataclass
class TrainDiffusionConfig:
    data: str = "outputs/targets"
    out_dir: str = "outputs/checkpoints/diffusion"
    diffusion: DiffusionConfig = field(default_factory=DiffusionConfig)
    still_frames: StillFramesConfig = field(default_factory=StillFramesConfig)
    trainer: TrainerConfig = field(default_factory=TrainerConfig)
    optim: OptimConfig = field(default_factory=OptimConfig)
    augment: AugmentConfig = field(default_factory=AugmentConfig)
    validation: ValidationConfig = field(default_factory=ValidationConfig)


def backend_default(backend: str, name: str, given: Any) -> Any:
    """``given`` unless it is ``None``, else the backend's default for ``name``."""
    return BACKEND_DEFAULTS[backend][name] if given is None else given


def resolve_defaults(cfg: TrainDiffusionConfig) -> TrainDiffusionConfig:
    """Fill every ``None`` field with the backend's default (in place; returns ``cfg``)."""
    b = cfg.diffusion.backend
    cfg.diffusion.steps = backend_default(b, "steps", cfg.diffusion.steps)
    cfg.optim.lr = backend_default(b, "lr", cfg.optim.lr)
    cfg.optim.warmup_steps = backend_default(b, "warmup_steps", cfg.optim.warmup_steps)
    cfg.optim.lr_schedule = backend_default(b, "lr_schedule", cfg.optim.lr_schedule)
    cfg.augment.color_jitter = list(backend_default(b, "color_jitter", cfg.augment.color_jitter))
    cfg.augment.crop_padding = backend_default(b, "crop_padding", cfg.augment.crop_padding)
    return cfg


@dataclass
class EvalTargetsConfig:
    """``genima eval targets``: accuracy of the drawn target spheres on held-out frames."""

    data: str = "outputs/targets"
    checkpoint: str = "outputs/checkpoints/diffusion"
    out_dir: str = "outputs/eval/targets"
    episodes: str = choice("held-out", "held-out", "all",
                           help="held-out: the episodes the checkpoint held out of training; all: every episode")
    max_frames: int = value(200, ge=1, help="frames spread evenly over the chosen episodes")
    steps: int | None = value(None, help="sampling steps; None: the checkpoint's default")
    seed: int = 0
    batch_size: int = value(8, ge=1)
    images: int = value(8, ge=0, help="frames written to samples.png (observation | generated | ground truth)")
    fit: bool = value(True, help="also fit one arm configuration to each frame's drawn spheres (the geometric "
                                 "agent's readout) and score its links in mm against the demonstration's target; "
                                 "reads the demonstrations the targets were rendered from")


@dataclass
class DrawConfig:
    """``genima draw``: the controller's training samples with a trained diffusion model's own drawings in place
    of the rendered spheres (beyond the paper; docs/decisions.md, "Controller on drawn targets")."""

    data: str = value("outputs/targets", help="a `genima render` out_dir holding the 'diffusion' and 'controller' "
                                              "variants of the same demonstrations")
    checkpoint: str = value("outputs/checkpoints/diffusion",
                            help="the diffusion model that draws: a training out_dir (its newest checkpoint) or a "
                                 "checkpoint folder")
    out_dir: str = value("outputs/targets_drawn", help="written: OUT/controller, a controller_samples store "
                                                       "(train_controller data=OUT)")
    steps: int | None = value(None, help="sampling steps; None: the checkpoint's default")
    seed: int = value(0, help="noise seed; each batch's is derived from it, the episode and the step")
    batch_size: int = value(16, ge=1, help="frames drawn per batch")
    workers: int = value(1, ge=0, help="worker processes, one thread each (0: in this process)")
