"""Logging, progress and library-noise helpers shared by all stages.

Progress (:func:`progress`) has three modes, :func:`progress_mode`: a tqdm bar on a terminal; plain lines,
one every ``GENIMA_PROGRESS_INTERVAL`` seconds (default 10), when stderr is a file or a pipe (CI, SLURM,
``nohup``), so a log shows that a long stage is alive without the bar's carriage returns; nothing with
``GENIMA_PROGRESS=0``. ``GENIMA_PROGRESS=1`` keeps the bar without a terminal.

:func:`filter_library_noise` (the CLI calls it once) drops messages that third-party libraries print on every
run and that say nothing about this run; every other warning and log line is kept.
"""

from __future__ import annotations

import logging
import os
import re
import sys
import warnings
from collections.abc import Iterable, Iterator
from typing import Literal, TextIO, TypeVar

from tqdm.auto import tqdm

T = TypeVar("T")

PROGRESS_ENV = "GENIMA_PROGRESS"
PROGRESS_INTERVAL_ENV = "GENIMA_PROGRESS_INTERVAL"
#: Seconds between progress lines without a terminal: a line per 10 s keeps an hour-long stage at 360 lines.
DEFAULT_PROGRESS_INTERVAL = 10.0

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


# --- progress ------------------------------------------------------------------------------------------------
ProgressMode = Literal["bar", "lines", "off"]


def progress_mode(stream: TextIO | None = None) -> ProgressMode:
    """How progress is shown on ``stream`` (stderr): ``GENIMA_PROGRESS`` (1 bar, 0 off), else a bar on a terminal
    and lines otherwise."""
    forced = os.environ.get(PROGRESS_ENV, "")
    if forced == "1":
        return "bar"
    if forced == "0":
        return "off"
    stream = stream or sys.stderr
    return "bar" if stream.isatty() else "lines"


def progress_interval() -> float:
    """Seconds between progress lines (``GENIMA_PROGRESS_INTERVAL``)."""
    raw = os.environ.get(PROGRESS_INTERVAL_ENV, "")
    try:
        return max(0.0, float(raw)) if raw else DEFAULT_PROGRESS_INTERVAL
    except ValueError:
        get_logger().warning(f"{PROGRESS_INTERVAL_ENV}={raw!r} is not a number of seconds; "
                             f"using {DEFAULT_PROGRESS_INTERVAL:g}")
        return DEFAULT_PROGRESS_INTERVAL


_TERMINAL_CONTROL = re.compile(r"\r|\x1b\[[0-9;]*[A-Za-z]")


class _LineWriter:
    """A file for tqdm that turns each redraw (``\\r`` + bar, cursor moves) into one plain line."""

    def __init__(self, stream: TextIO):
        self.stream = stream

    def write(self, text: str) -> int:
        line = _TERMINAL_CONTROL.sub("", text).rstrip()
        if line:
            self.stream.write(line + "\n")
        return len(text)

    def flush(self) -> None:
        self.stream.flush()


def progress(iterable: Iterable[T] | None = None, desc: str = "", total: int | None = None,
             unit: str = "it", disable: bool | None = None) -> Iterator[T]:
    """A progress display on stderr in the mode of :func:`progress_mode`; ``disable=True`` hides it."""
    mode = "off" if disable else progress_mode()
    if mode == "lines":
        interval = progress_interval()
        return tqdm(iterable, desc=desc, total=total, unit=unit, file=_LineWriter(sys.stderr), ascii=True,
                    mininterval=interval, maxinterval=max(interval, 1.0), leave=True)
    return tqdm(iterable, desc=desc, total=total, unit=unit, disable=mode == "off", dynamic_ncols=True,
                leave=False)


# --- library noise -------------------------------------------------------------------------------------------
#: Warnings to ignore: (category, start of the message). torch deprecated ``LeafSpec``, which Lightning still
#: uses on every step; nothing a genima user can change.
NOISY_WARNINGS: tuple[tuple[type[Warning], str], ...] = (
    (FutureWarning, "`isinstance(treespec, LeafSpec)` is deprecated"),
)

#: Log records to drop: (logger name, message regex). Lightning advertises its cloud logger (litlogger) at
#: every Trainer start, through whichever rank-zero logger is installed, and lists the accelerators it did not
#: find ("GPU available: False, used: False", "TPU available: False, ..."); a found one is still shown.
NOISY_RECORDS: tuple[tuple[str, str], ...] = (
    ("lightning.pytorch.utilities.rank_zero", r"litlogger"),
    ("lightning.fabric.utilities.rank_zero", r"litlogger"),
    ("lightning.pytorch.utilities.rank_zero", r"^(GPU|TPU|HPU) available: False"),
)

#: Log records shown once per process, repeats dropped: diffusers says a model "should be kept in float32"
#: each time it is cast (every checkpoint load and every evaluation worker).
REPEATED_RECORDS: tuple[tuple[str, str], ...] = (
    ("diffusers.models.modeling_utils", r"should be kept in float32"),
)


class _DropRecords(logging.Filter):
    """Drops records matching ``pattern``; with ``once``, only the repeats of a message already shown."""

    def __init__(self, pattern: str, once: bool = False):
        super().__init__()
        self.pattern, self.once = re.compile(pattern), once
        self.seen: set[str] = set()

    def filter(self, record: logging.LogRecord) -> bool:
        message = record.getMessage()
        if not self.pattern.search(message):
            return True
        if not self.once or message in self.seen:
            return False
        self.seen.add(message)
        return True


def filter_library_noise() -> None:
    """Silence the known library noise (:data:`NOISY_WARNINGS`, :data:`NOISY_RECORDS`, :data:`REPEATED_RECORDS`,
    wandb's start and end banner via ``WANDB_QUIET``, which keeps its warnings); calling it again adds nothing."""
    inherited = [w for w in os.environ.get("PYTHONWARNINGS", "").split(",") if w]
    for category, message in NOISY_WARNINGS:
        warnings.filterwarnings("ignore", message=re.escape(message), category=category)
        # worker processes start with PYTHONWARNINGS, whose entries match a message's start and end at a comma
        entry = f"ignore:{re.split('[,:]', message)[0]}:{category.__name__}"
        if entry not in inherited:
            inherited.append(entry)
    os.environ["PYTHONWARNINGS"] = ",".join(inherited)
    for name, pattern, once in [(n, p, False) for n, p in NOISY_RECORDS] + [(n, p, True) for n, p in REPEATED_RECORDS]:
        logger = logging.getLogger(name)
        if not any(isinstance(f, _DropRecords) and f.pattern.pattern == pattern for f in logger.filters):
            logger.addFilter(_DropRecords(pattern, once))
    if not (os.environ.get("WANDB_QUIET") or os.environ.get("WANDB_SILENT")):
        os.environ["WANDB_QUIET"] = "true"  # a user's own setting wins
