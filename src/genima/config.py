"""Config machinery: dataclass field helpers, YAML profiles and ``key=value`` overrides validated by omegaconf.

Each stage declares its own config dataclasses with :func:`choice`, :func:`subset` and :func:`value` (which carry
the help text and allowed values shown by ``genima <command> --help``); the command table (:mod:`genima.cli`)
assembles them into one root config with a section per command. Sources merge in order: defaults, each
``--config FILE`` (a whole-profile YAML, e.g. ``params.yaml``), then command-line overrides, which are relative
to the command's section (``genima render K=10`` sets ``render.K``).

Unknown keys, wrong types, values outside their allowed set and missing required values are refused with
the full key path and the source that set them.
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
from pathlib import Path
from typing import Any, TypeVar

import yaml
from omegaconf import MISSING, DictConfig, OmegaConf
from omegaconf.errors import ConfigKeyError, MissingMandatoryValue, OmegaConfBaseException, ValidationError

from genima.errors import GenimaError

__all__ = ["MISSING", "ConfigError", "annotated_yaml", "choice", "constraint_text", "from_dict", "load_root",
           "load_section", "resolved_yaml", "save_resolved_config", "subset", "to_dict", "value"]

T = TypeVar("T")


class ConfigError(GenimaError, ValueError):
    """A config that cannot be used; the message names the key and where it came from."""

    exit_code = 2


# --- declaring fields ----------------------------------------------------------------------------------------
def choice(default: Any, *allowed: Any, help: str = "") -> Any:
    """A dataclass field whose value must be one of ``allowed``; checked with its full key path at load."""
    if default not in allowed:
        raise ValueError(f"default {default!r} not in {allowed}")
    return dataclasses.field(default=default, metadata={"choices": tuple(allowed), "help": help})


def subset(default: list[Any], *allowed: Any, help: str = "") -> Any:
    """A list field whose items must each be one of ``allowed``."""
    bad = [d for d in default if d not in allowed]
    if bad:
        raise ValueError(f"defaults {bad} not in {allowed}")
    return dataclasses.field(
        default_factory=lambda: list(default), metadata={"subset_of": tuple(allowed), "help": help}
    )


def value(default: Any, help: str = "", **checks: Any) -> Any:
    """A field with optional numeric bounds: ``value(1e-4, ge=0)``; ``gt``, ``ge``, ``lt``, ``le``; a list with
    ``nonempty=True`` must hold at least one item."""
    if isinstance(default, (list, dict)):
        return dataclasses.field(default_factory=lambda: type(default)(default), metadata={"help": help, **checks})
    return dataclasses.field(default=default, metadata={"help": help, **checks})


_BOUNDS = (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<="))


def constraint_text(metadata: Any) -> str:
    """What a field's metadata allows, in words: ``one of: a, b``, ``any of: a, b`` or ``>= 1, <= 22``."""
    parts = []
    if "choices" in metadata:
        parts.append("one of: " + ", ".join(_flow(c) for c in metadata["choices"]))
    if "subset_of" in metadata:
        parts.append("any of: " + ", ".join(_flow(c) for c in metadata["subset_of"]))
    parts += [f"{sign} {metadata[op]}" for op, sign in _BOUNDS if op in metadata]
    return ", ".join(parts)


# --- loading -------------------------------------------------------------------------------------------------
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
        hint = (" (an empty value means null; for an empty string write key=\"''\")"
                if "Incompatible value 'None'" in msg else "")
        return ConfigError(f"{source}: invalid value for config key '{key}': {msg}{hint}")
    return ConfigError(f"{source}: bad config at '{key}': {msg}")


def _merge(base: DictConfig, other: Any, source: str, prefix: str = "") -> DictConfig:
    try:
        return OmegaConf.merge(base, other)  # type: ignore[return-value]
    except OmegaConfBaseException as exc:
        raise _describe(exc, source, prefix) from None


def _check_constraints(obj: Any, path: str) -> None:
    """Walk dataclass instances and check ``choices``/``subset_of``/bounds metadata (see :func:`choice`)."""
    if not dataclasses.is_dataclass(obj):
        return
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        key = f"{path}.{f.name}" if path else f.name
        meta = f.metadata
        if "choices" in meta and v not in meta["choices"]:
            raise ConfigError(f"config key '{key}' = {v!r} is not one of {list(meta['choices'])}")
        if meta.get("nonempty") and not v:
            raise ConfigError(f"config key '{key}' is empty; give at least one value")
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


def load_root(schema: type, config_files: list[str | Path] | None = None, section: str | None = None,
              overrides: list[str] | None = None) -> DictConfig:
    """Merge the defaults of ``schema`` (a root dataclass), YAML files and overrides (relative to ``section``
    when given) into one DictConfig."""
    cfg: DictConfig = OmegaConf.structured(schema)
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


def load_section(schema: type, section: str, config_files: list[str | Path] | None = None,
                 overrides: list[str] | None = None) -> Any:
    """The typed, validated dataclass of one section of the root config ``schema``."""
    if section not in {f.name for f in dataclasses.fields(schema)}:
        raise ConfigError(f"unknown config section '{section}'")
    root = load_root(schema, config_files, section, overrides)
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


def _flow(value: Any) -> str:
    """One value as YAML on one line (what an override or a profile would write)."""
    text = yaml.safe_dump(value, default_flow_style=True, width=2**31).strip()
    return text.removesuffix("\n...").strip()


#: Where ``# comments`` start in :func:`annotated_yaml`, unless a line is longer.
COMMENT_COLUMN = 36


def annotated_yaml(cfg: Any) -> str:
    """``cfg`` (a config dataclass instance) as YAML with each key's help and allowed values or bounds as a
    comment beside its value; still valid YAML, so it can be copied into a profile."""
    rows: list[tuple[str, str]] = []

    def walk(obj: Any, indent: str) -> None:
        for f in dataclasses.fields(obj):
            v = getattr(obj, f.name)
            note = "; ".join(t for t in (f.metadata.get("help", ""), constraint_text(f.metadata)) if t)
            if dataclasses.is_dataclass(v):
                rows.append((f"{indent}{f.name}:", note))
                walk(v, indent + "  ")
            else:
                rows.append((f"{indent}{f.name}: {_flow(v)}", note))

    walk(cfg, "")
    width = min(COMMENT_COLUMN, max(len(left) for left, _ in rows))
    return "".join(f"{left:<{width}}  # {note}\n" if note else f"{left}\n" for left, note in rows)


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
