"""The root config: one section per command, each the config dataclass of the stage that runs it.

:mod:`genima.config` holds the machinery; this module assembles the sections (for the command table,
:mod:`genima.cli`, and for what checks whole profiles, :mod:`genima.ablations`). A profile YAML
(``params.yaml``, ``configs/paper.yaml``, ``pipelines/results/params.yaml``) has one key per section.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from genima.bench.config import BenchConfig
from genima.config import ConfigError, load_section
from genima.control.config import EvalActionsConfig, TrainControllerConfig
from genima.diffusion.config import DrawConfig, EvalTargetsConfig, TrainDiffusionConfig
from genima.evaluate.config import AblationsConfig, EvalConfig
from genima.lerobot.config import ExportLerobotConfig, ImportLerobotConfig
from genima.quickstart import QuickstartConfig
from genima.report.config import ReportConfig
from genima.repro import ReproConfig
from genima.rig.config import RigFromSimConfig
from genima.serve.config import ServeConfig
from genima.sim.config import CollectConfig, PreviewConfig
from genima.targets.config import RenderConfig, RenderPreviewConfig


def _rgb_baseline(backend: str, out_dir: str) -> TrainControllerConfig:
    cfg = TrainControllerConfig(out_dir=out_dir)
    cfg.controller.inputs, cfg.controller.backend = "rgb", backend
    return cfg


def _susie() -> TrainDiffusionConfig:
    cfg = TrainDiffusionConfig(out_dir="outputs/checkpoints/susie")
    cfg.diffusion.target = "susie"
    return cfg


@dataclass
class GenimaConfig:
    """The whole run: one section per command. Defaults are the ``tiny`` profile."""

    profile: str = "tiny"
    collect: CollectConfig = field(default_factory=CollectConfig)
    #: held-out demonstrations (``genima collect --section collect_val``): other seeds, their own folder
    collect_val: CollectConfig = field(default_factory=lambda: CollectConfig(
        split="val", seed=500_000, episodes_per_task=3, out_dir="outputs/demos/val"))
    render: RenderConfig = field(default_factory=RenderConfig)
    #: targets of the held-out demonstrations, for the target-accuracy metric (``--section render_val``)
    render_val: RenderConfig = field(default_factory=lambda: RenderConfig(
        demos="outputs/demos/val", out_dir="outputs/targets_val"))
    train_diffusion: TrainDiffusionConfig = field(default_factory=TrainDiffusionConfig)
    #: the controller's training samples drawn by the trained diffusion model (``genima draw``)
    draw: DrawConfig = field(default_factory=DrawConfig)
    train_controller: TrainControllerConfig = field(default_factory=TrainControllerConfig)
    #: the paper's ACT baseline: the same controller on raw RGB (``genima train controller --section
    #: train_act_baseline``), with its own training budget
    train_act_baseline: TrainControllerConfig = field(
        default_factory=lambda: _rgb_baseline("act", "outputs/checkpoints/act_baseline"))
    #: the paper's Diffusion Policy baseline on raw RGB (``--section train_dp_baseline``)
    train_dp_baseline: TrainControllerConfig = field(
        default_factory=lambda: _rgb_baseline("diffusion-policy", "outputs/checkpoints/dp_baseline"))
    #: the SuSIE baseline's goal-image model (``genima train diffusion --section train_susie``)
    train_susie: TrainDiffusionConfig = field(default_factory=_susie)
    eval: EvalConfig = field(default_factory=EvalConfig)
    eval_targets: EvalTargetsConfig = field(default_factory=EvalTargetsConfig)
    eval_actions: EvalActionsConfig = field(default_factory=EvalActionsConfig)
    report: ReportConfig = field(default_factory=ReportConfig)
    serve: ServeConfig = field(default_factory=ServeConfig)
    ablations: AblationsConfig = field(default_factory=AblationsConfig)
    quickstart: QuickstartConfig = field(default_factory=QuickstartConfig)
    repro: ReproConfig = field(default_factory=ReproConfig)
    bench: BenchConfig = field(default_factory=BenchConfig)
    sim_preview: PreviewConfig = field(default_factory=PreviewConfig)
    render_preview: RenderPreviewConfig = field(default_factory=RenderPreviewConfig)
    rig_from_sim: RigFromSimConfig = field(default_factory=RigFromSimConfig)
    export_lerobot: ExportLerobotConfig = field(default_factory=ExportLerobotConfig)
    import_lerobot: ImportLerobotConfig = field(default_factory=ImportLerobotConfig)


SECTIONS: tuple[str, ...] = tuple(f.name for f in fields(GenimaConfig) if f.name != "profile")


def load_config(section: str, config_files: list[str | Path] | None = None,
                overrides: list[str] | None = None) -> Any:
    """The typed, validated config of one command's ``section`` of :class:`GenimaConfig`."""
    if section not in SECTIONS:
        raise ConfigError(f"unknown config section '{section}'; valid: {list(SECTIONS)}")
    return load_section(GenimaConfig, section, config_files, overrides)


def sections_like(section: str) -> list[str]:
    """Sections with the same schema as ``section`` (``collect`` -> ``collect``, ``collect_val``)."""
    defaults = GenimaConfig()
    want = type(getattr(defaults, section))
    return [s for s in SECTIONS if type(getattr(defaults, s)) is want]
