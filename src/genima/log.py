"""Logging and progress helpers shared by all stages."""

from __future__ import annotations

import logging
import sys
from collections.abc import Iterable, Iterator
from typing import TypeVar

from tqdm.auto import tqdm

T = TypeVar("T")

_CONFIGURED = False


def get_logger(name: str = "genima") -> logging.Logger:
    """The package logger, configured once to print ``genima: message`` on stderr."""
    global _CONFIGURED
    if not _CONFIGURED:
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("%(name)s: %(message)s"))
        root = logging.getLogger("genima")
        root.addHandler(handler)
        root.setLevel(logging.INFO)
        root.propagate = False
        _CONFIGURED = True
    return logging.getLogger(name)


def progress(iterable: Iterable[T] | None = None, desc: str = "", total: int | None = None,
             unit: str = "it", disable: bool | None = None) -> Iterator[T]:
    """A tqdm bar on stderr; hidden when stderr is not a terminal unless GENIMA_PROGRESS=1."""
    import os

    if disable is None:
        disable = not (sys.stderr.isatty() or os.environ.get("GENIMA_PROGRESS") == "1")
    return tqdm(iterable, desc=desc, total=total, unit=unit, disable=disable, dynamic_ncols=True, leave=False)
