"""Diffusion-agent configs (pixel, SD-Turbo, SDXL-Turbo, InstructPix2Pix, SuSIE) and `genima train diffusion`."""

from __future__ import annotations

from dataclasses import dataclass, field

from genima.cfg import choice
from genima.training.config import TrainerConfig


@dataclass
class DiffusionConfig:
    backend: str = choice("pixel", "pixel", "sd-turbo", "sdxl-turbo", "instruct-pix2pix")
    target: str = choice("spheres", "spheres", "susie", help="susie: the future observation instead of spheres")
    model_id: str = ""  # hub id or local diffusers folder; empty: the backend's default


@dataclass
class TrainDiffusionConfig:
    data: str = "outputs/targets"
    out_dir: str = "outputs/checkpoints/diffusion"
    diffusion: DiffusionConfig = field(default_factory=DiffusionConfig)
    trainer: TrainerConfig = field(default_factory=TrainerConfig)
