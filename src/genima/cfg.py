"""Small helpers for declaring config dataclasses (kept apart from loading to avoid import cycles)."""

from __future__ import annotations

import dataclasses
from typing import Any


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
    """A field with optional numeric bounds: ``value(1e-4, ge=0)``; ``gt``, ``ge``, ``lt``, ``le``."""
    if isinstance(default, (list, dict)):
        return dataclasses.field(default_factory=lambda: type(default)(default), metadata={"help": help, **checks})
    return dataclasses.field(default=default, metadata={"help": help, **checks})
