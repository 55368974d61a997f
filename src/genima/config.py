"""Structured configs: dataclasses validated by omegaconf, YAML profiles, ``key=value`` overrides.

Every command reads one *section* of the root :class:`GenimaConfig` (``collect``, ``render``,
``train_diffusion`` ...). Defaults of the dataclasses are the ``tiny`` profile, so a bare command runs on a
CPU in minutes; ``configs/paper.yaml`` holds the paper's settings. Sources merge in order: defaults, each
``--config FILE`` (a whole-profile YAML, e.g. ``params.yaml``), then command-line overrides, which are
relative to the command's section (``genima render K=10`` sets ``render.K``).

Unknown keys, wrong types, values outside their allowed set and missing required values are refused with
the full key path and the source that set them.
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

from omegaconf import MISSING, DictConfig, OmegaConf
from omegaconf.errors import ConfigKeyError, MissingMandatoryValue, OmegaConfBaseException, ValidationError

from genima.bench.config import BenchConfig
from genima.control.config import TrainControllerConfig
from genima.diffusion.config import DrawConfig, TrainDiffusionConfig
from genima.errors import GenimaError
from genima.evaluate.config import EvalConfig, EvalTargetsConfig, ReportConfig
from genima.sim.config import CollectConfig, PreviewConfig
from genima.targets.config import RenderConfig, RenderPreviewConfig

__all__ = ["MISSING", "ConfigError", "GenimaConfig", "load_config", "resolved_yaml", "save_resolved_config"]

T = TypeVar("T")


class ConfigError(GenimaError, ValueError):
    """A config that cannot be used; the message names the key and where it came from."""

    exit_code = 2


@dataclass
class QuickstartConfig:
    """``genima quickstart``: the tiny pipeline (``dvc repro`` of ``dvc.yaml``) from nothing to a report."""

    stages: list[str] = field(default_factory=list)  # empty: all stages up to the report
    force: bool = False  # rerun stages even when DVC finds them up to date
    report: str = "outputs/report/report.html"
    stage_times: str = "outputs/pipeline_times.json"  # wall time per stage of this run (docs/benchmarks.md)


def _act_baseline() -> TrainControllerConfig:
    cfg = TrainControllerConfig(out_dir="outputs/checkpoints/act_baseline")
    cfg.controller.inputs = "rgb"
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
    train_controller: TrainControllerConfig = field(default_factory=TrainControllerConfig)
    #: the paper's ACT baseline: the same controller on raw RGB (``genima train controller --section
    #: train_act_baseline``), with its own training budget
    train_act_baseline: TrainControllerConfig = field(default_factory=_act_baseline)
    #: the diffusion agent's drawings of the training frames (``genima draw``), for ``train_controller.drawn_data``
    draw: DrawConfig = field(default_factory=DrawConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    eval_targets: EvalTargetsConfig = field(default_factory=EvalTargetsConfig)
    report: ReportConfig = field(default_factory=ReportConfig)
    quickstart: QuickstartConfig = field(default_factory=QuickstartConfig)
    bench: BenchConfig = field(default_factory=BenchConfig)
    sim_preview: PreviewConfig = field(default_factory=PreviewConfig)
    render_preview: RenderPreviewConfig = field(default_factory=RenderPreviewConfig)


SECTIONS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(GenimaConfig) if f.name != "profile")


def _describe(exc: OmegaConfBaseException, source: str, prefix: str = "") -> ConfigError:
    key = getattr(exc, "full_key", None) or ""
    if prefix and key and not key.startswith(prefix):
        key = f"{prefix}.{key}"
    msg = str(exc).split("\n")[0]
    if isinstance(exc, ConfigKeyError):
        return ConfigError(f"{source}: unknown config key '{key}' ({msg})")
    if isinstance(exc, MissingMandatoryValue):
        return ConfigError(f"{source}: missing required config key '{key}'")
    if isinstance(exc, ValidationError):
        return ConfigError(f"{source}: invalid value for config key '{key}': {msg}")
    return ConfigError(f"{source}: bad config at '{key}': {msg}")


def _merge(base: DictConfig, other: Any, source: str, prefix: str = "") -> DictConfig:
    try:
        return OmegaConf.merge(base, other)  # type: ignore[return-value]
    except OmegaConfBaseException as exc:
        raise _describe(exc, source, prefix) from None


def _check_constraints(obj: Any, path: str) -> None:
    """Walk dataclass instances and check ``choices``/``subset_of``/bounds metadata (see :mod:`genima.cfg`)."""
    if not dataclasses.is_dataclass(obj):
        return
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        key = f"{path}.{f.name}" if path else f.name
        meta = f.metadata
        if "choices" in meta and v not in meta["choices"]:
            raise ConfigError(f"config key '{key}' = {v!r} is not one of {list(meta['choices'])}")
        if "subset_of" in meta:
            bad = [x for x in v if x not in meta["subset_of"]]
            if bad:
                raise ConfigError(f"config key '{key}': {bad} not among {list(meta['subset_of'])}")
        for op, test in (("gt", lambda a, b: a > b), ("ge", lambda a, b: a >= b),
                         ("lt", lambda a, b: a < b), ("le", lambda a, b: a <= b)):
            if op in meta and v is not None and not test(v, meta[op]):
                raise ConfigError(f"config key '{key}' = {v!r} must be {op} {meta[op]}")
        if dataclasses.is_dataclass(v):
            _check_constraints(v, key)


def load_root(config_files: list[str | Path] | None = None, section: str | None = None,
              overrides: list[str] | None = None) -> DictConfig:
    """Merge defaults, YAML files and overrides (relative to ``section`` when given) into one DictConfig."""
    cfg: DictConfig = OmegaConf.structured(GenimaConfig)
    for path in config_files or []:
        path = Path(path)
        if not path.is_file():
            raise ConfigError(f"config file not found: {path}")
        try:
            loaded = OmegaConf.load(path)
        except Exception as exc:  # yaml errors come in many types
            raise ConfigError(f"{path}: not valid YAML: {exc}") from None
        cfg = _merge(cfg, loaded, str(path))
    if overrides:
        for item in overrides:
            if "=" not in item:
                raise ConfigError(f"override '{item}' is not of the form key=value")
        try:
            dot = OmegaConf.from_dotlist(list(overrides))
        except OmegaConfBaseException as exc:
            raise ConfigError(f"command line: cannot parse overrides {overrides}: {exc}") from None
        if section:
            dot = OmegaConf.create({section: dot})
        cfg = _merge(cfg, dot, "command line")
    return cfg


def sections_like(section: str) -> list[str]:
    """Sections with the same schema as ``section`` (``collect`` -> ``collect``, ``collect_val``)."""
    want = _section_types()[section]
    return [s for s, t in _section_types().items() if t is want]


def _section_types() -> dict[str, type]:
    defaults = GenimaConfig()
    return {s: type(getattr(defaults, s)) for s in SECTIONS}


def load_config(section: str, config_files: list[str | Path] | None = None,
                overrides: list[str] | None = None) -> Any:
    """The typed, validated dataclass of one command's section."""
    if section not in SECTIONS:
        raise ConfigError(f"unknown config section '{section}'; valid: {list(SECTIONS)}")
    root = load_root(config_files, section, overrides)
    try:
        node = root[section]
        OmegaConf.resolve(node)
        obj = OmegaConf.to_object(node)
    except OmegaConfBaseException as exc:
        raise _describe(exc, "config", section) from None
    _check_constraints(obj, section)
    return obj


def to_dict(cfg: Any) -> dict[str, Any]:
    """A plain dict of a config dataclass (for JSON, checkpoints and trackers)."""
    return OmegaConf.to_container(OmegaConf.structured(cfg), resolve=True)  # type: ignore[return-value]


def from_dict(schema: type[T], data: dict[str, Any], source: str = "stored config") -> T:
    """Rebuild a config dataclass from a dict saved earlier (checkpoints), refusing unknown keys."""
    merged = _merge(OmegaConf.structured(schema), data, source)
    return OmegaConf.to_object(merged)  # type: ignore[return-value]


def resolved_yaml(cfg: Any) -> str:
    return OmegaConf.to_yaml(OmegaConf.structured(cfg), resolve=True)


def save_resolved_config(cfg: Any, out_dir: str | Path, name: str = "config.yaml") -> Path:
    """Write the resolved config next to a stage's outputs, atomically."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    target = out / name
    fd, tmp = tempfile.mkstemp(dir=out, prefix=f".{name}.", suffix=".tmp")
    with os.fdopen(fd, "w") as fh:
        fh.write(resolved_yaml(cfg))
    os.replace(tmp, target)
    return target
