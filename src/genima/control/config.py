"""Controller configs (ACT, Diffusion Policy) and `genima train controller`."""

from __future__ import annotations

from dataclasses import dataclass, field

from genima.cfg import choice, value
from genima.training.config import TrainerConfig


@dataclass
class ControllerConfig:
    backend: str = choice("act", "act", "diffusion-policy")
    inputs: str = choice("genima", "genima", "full_context", "rgb",
                         help="genima: spheres over random backgrounds; full_context: spheres over the observation;"
                              " rgb: raw observation (the ACT / Diffusion Policy baselines)")
    chunk_size: int = value(20, ge=1)


@dataclass
class TrainControllerConfig:
    data: str = "outputs/targets"
    out_dir: str = "outputs/checkpoints/controller"
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    trainer: TrainerConfig = field(default_factory=TrainerConfig)
