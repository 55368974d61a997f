"""Atomic file writes: write to a temporary name in the same directory, then rename.

An interrupted writer leaves either the old file or the new one, never half of either.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any


@contextlib.contextmanager
def atomic_path(target: str | Path, suffix: str = "") -> Iterator[Path]:
    """Yield a temporary path beside ``target``; on success rename it over ``target``, on error remove it.

    Works for files and directories (a directory is renamed whole; an existing target directory is
    replaced).
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.parent / f".{target.name}.tmp-{os.getpid()}-{next(tempfile._get_candidate_names())}{suffix}"
    try:
        yield tmp
        if tmp.is_dir() and target.is_dir():
            old = target.parent / f".{target.name}.old-{os.getpid()}"
            os.replace(target, old)
            os.replace(tmp, target)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, target)
    except BaseException:
        if tmp.is_dir():
            shutil.rmtree(tmp, ignore_errors=True)
        elif tmp.exists():
            tmp.unlink()
        raise


def write_json(target: str | Path, data: Any, indent: int = 2) -> Path:
    """Write JSON atomically."""
    with atomic_path(target) as tmp:
        tmp.write_text(json.dumps(data, indent=indent, sort_keys=False, default=_json_default) + "\n")
    return Path(target)


def write_text(target: str | Path, text: str) -> Path:
    with atomic_path(target) as tmp:
        tmp.write_text(text)
    return Path(target)


def write_bytes(target: str | Path, data: bytes) -> Path:
    with atomic_path(target) as tmp:
        tmp.write_bytes(data)
    return Path(target)


def read_json(path: str | Path) -> Any:
    """Read JSON, naming the file in the error when it is missing or not valid JSON."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: file not found")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not valid JSON ({exc})") from None


def _json_default(obj: Any) -> Any:
    import numpy as np

    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.floating,)):
        return float(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


#: How a stage treats outputs left by a run with other settings: "error" (default: refuse, a person decides) or
#: "replace" (delete and redo; what pipelines want, where outputs are DVC-managed). Set with the CLI's
#: ``--on-stale replace`` or the environment variable ``GENIMA_ON_STALE``.
ON_STALE_ENV = "GENIMA_ON_STALE"


def replace_stale(path: str | Path, reason: str) -> bool:
    """Delete ``path`` (a stage's earlier output that no longer matches) when the policy is "replace".

    Returns True when it was deleted; False means the caller must refuse with ``reason``.
    """
    policy = os.environ.get(ON_STALE_ENV, "error")
    if policy not in ("error", "replace"):
        raise ValueError(f"{ON_STALE_ENV}={policy!r}: expected 'error' or 'replace'")
    if policy != "replace":
        return False
    from genima.log import get_logger

    get_logger(__name__).warning(f"{path}: {reason}; replacing it ({ON_STALE_ENV}=replace)")
    path = Path(path)
    if path.is_dir():
        shutil.rmtree(path)
    elif path.exists():
        path.unlink()
    return True
