"""Configs of `genima eval`, `genima eval targets` and `genima report`."""

from __future__ import annotations

from dataclasses import dataclass, field

from genima.cfg import choice, value
from genima.sim.config import SimConfig


@dataclass
class EvalConfig:
    agent: str = choice("genima", "genima", "oracle", "expert", "act", "diffusion-policy", "susie")
    tasks: list[str] = field(default_factory=lambda: ["open_drawer", "push_button", "open_box"])
    episodes: int = value(10, ge=1)
    seed: int = 1_000_000
    workers: int = value(2, ge=1)
    out_dir: str = "outputs/eval/genima"
    diffusion_checkpoint: str = "outputs/checkpoints/diffusion"
    controller_checkpoint: str = "outputs/checkpoints/controller"
    execution_horizon: int = value(20, ge=1)
    sim: SimConfig = field(default_factory=SimConfig)


@dataclass
class EvalTargetsConfig:
    data: str = "outputs/targets"
    checkpoint: str = "outputs/checkpoints/diffusion"
    out_dir: str = "outputs/eval/targets"


@dataclass
class ReportConfig:
    results: list[str] = field(default_factory=lambda: ["outputs/eval"])
    out_dir: str = "outputs/report"
