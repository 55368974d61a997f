"""The LeRobotDataset v3.0 layout, as ``lerobot`` 0.6 writes and reads it, and genima's part of it.

A dataset root holds ``meta/info.json`` (format version, fps, the features and the file patterns),
``meta/stats.json`` (per-feature min, max, mean, std, count and quantiles, which LeRobot's policies normalize
with), ``meta/tasks.parquet`` (the task strings), ``meta/episodes/chunk-XXX/file-XXX.parquet`` (one row per
episode: its length, its rows in the data files, its own stats) and ``data/chunk-XXX/file-XXX.parquet`` (one
row per frame, with the Hugging Face ``datasets`` features schema). Frames are stored as PNG (the ``image``
dtype), losslessly; LeRobot's ``video`` dtype (mp4) is not written (docs/decisions.md, "LeRobot export").

Features: ``observation.images.<view>`` per camera, ``observation.state`` (float32: the 7 joint positions and
the gripper, 1 open / 0 closed), ``action`` (float32: the 7 commanded joint positions and the gripper command)
and the task string, as LeRobot's policies expect them. Everything else of a genima episode, exact, goes into
``genima.<array>`` features (float64 joints and actions, camera extrinsics and intrinsics, link poses), which
LeRobot's policies leave alone (they read ``observation.*`` and ``action`` only), and ``meta/genima.json`` keeps
the store's ``dataset.json`` and each episode's key and metadata.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from genima.errors import GenimaError
from genima.fileio import read_json

CODEBASE_VERSION = "v3.0"
INFO = Path("meta/info.json")
STATS = Path("meta/stats.json")
TASKS = Path("meta/tasks.parquet")
GENIMA = Path("meta/genima.json")
CHUNK_FILE = "chunk-{chunk_index:03d}/file-{file_index:03d}"
DATA_PATTERN = "data/" + CHUNK_FILE + ".parquet"
EPISODES_PATTERN = "meta/episodes/" + CHUNK_FILE + ".parquet"
#: files per chunk folder and MB per file, LeRobot's defaults
CHUNKS_SIZE = 1000
VIDEO_FILE_MB = 200

STATE = "observation.state"
ACTION = "action"
EXTRA = "genima."
#: the columns LeRobot adds to every frame
INDEX_FEATURES: dict[str, dict[str, Any]] = {
    "timestamp": {"dtype": "float32", "shape": [1], "names": None},
    "frame_index": {"dtype": "int64", "shape": [1], "names": None},
    "episode_index": {"dtype": "int64", "shape": [1], "names": None},
    "index": {"dtype": "int64", "shape": [1], "names": None},
    "task_index": {"dtype": "int64", "shape": [1], "names": None},
}
QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)
QUANTILE_NAMES = tuple(f"q{round(q * 100):02d}" for q in QUANTILES)


class LerobotFormatError(GenimaError):
    """A folder that is not a LeRobotDataset v3, or one this reader cannot take; the message names the file."""

    exit_code = 2


def require_libraries() -> None:
    """The parquet libraries of the ``lerobot`` extra, or a one-line error saying how to install them."""
    try:
        import datasets  # noqa: F401
        import pandas  # noqa: F401
        import pyarrow  # noqa: F401
    except ImportError as exc:
        raise LerobotFormatError(f"LeRobot datasets need the lerobot extra ({exc.name} is missing): "
                                 "pip install 'genima[lerobot]'") from None


def image_key(view: str) -> str:
    return f"observation.images.{view}"


def chunk_file(i: int) -> tuple[int, int]:
    """The (chunk, file) indices of the ``i``-th file."""
    return i // CHUNKS_SIZE, i % CHUNKS_SIZE


def read_info(root: Path) -> dict[str, Any]:
    """``meta/info.json`` of a v3.0 dataset; anything else is refused by name."""
    path = root / INFO
    if not path.is_file():
        raise LerobotFormatError(f"{root}: not a LeRobotDataset (no {INFO})")
    info = read_json(path)
    version = info.get("codebase_version")
    if version != CODEBASE_VERSION:
        raise LerobotFormatError(f"{path}: codebase_version {version!r}; this reader takes {CODEBASE_VERSION!r} "
                                 "(convert older datasets with lerobot's convert_dataset_v21_to_v30)")
    for key in ("fps", "features", "data_path"):
        if key not in info:
            raise LerobotFormatError(f"{path}: no '{key}'")
    return info


def hf_features(features: dict[str, dict[str, Any]]) -> Any:
    """The Hugging Face ``datasets.Features`` of a LeRobot features dict, mapped as ``lerobot`` maps them."""
    import datasets

    arrays = {2: datasets.Array2D, 3: datasets.Array3D, 4: datasets.Array4D, 5: datasets.Array5D}
    out = {}
    for key, ft in features.items():
        shape = tuple(ft["shape"])
        if ft["dtype"] == "image":
            out[key] = datasets.Image()
        elif shape == (1,):
            out[key] = datasets.Value(ft["dtype"])
        elif len(shape) == 1:
            out[key] = datasets.List(datasets.Value(ft["dtype"]), length=shape[0])
        elif len(shape) in arrays:
            out[key] = arrays[len(shape)](shape=shape, dtype=ft["dtype"])
        else:
            raise ValueError(f"feature {key}: shape {list(shape)} has no datasets type")
    return datasets.Features(out)


def stats(values: np.ndarray, image: bool = False) -> dict[str, np.ndarray]:
    """LeRobot's statistics of one feature over frames (axis 0): for images per channel, in [0, 1], shaped
    (3, 1, 1); for other features per element, flattened after the frame axis as LeRobot keeps them."""
    if image:
        x = values.astype(np.float64) / 255.0
        x = np.moveaxis(x, -1, 1).reshape(x.shape[0], x.shape[-1], -1)  # (N, C, H*W)
        x = np.moveaxis(x, 1, 0).reshape(x.shape[1], -1).T  # (N*H*W, C)
        shape: tuple[int, ...] = (x.shape[1], 1, 1)
    else:
        x = values.reshape(values.shape[0], -1).astype(np.float64)
        shape = (x.shape[1],)
    out = {"min": x.min(0), "max": x.max(0), "mean": x.mean(0), "std": x.std(0)}
    out |= dict(zip(QUANTILE_NAMES, np.quantile(x, QUANTILES, axis=0), strict=True))
    out = {k: v.reshape(shape) for k, v in out.items()}
    out["count"] = np.array([values.shape[0]])
    return out


def pool(per_episode: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """The dataset's statistics from its episodes': exact min, max, mean and std, count-weighted quantiles (as
    LeRobot aggregates them)."""
    counts = np.array([float(s["count"][0]) for s in per_episode])
    w = counts / counts.sum()

    def weighted(name: str) -> np.ndarray:
        return np.tensordot(w, np.stack([s[name] for s in per_episode]), axes=1)

    mean = weighted("mean")
    second = np.tensordot(w, np.stack([s["std"] ** 2 + s["mean"] ** 2 for s in per_episode]), axes=1)
    out = {"min": np.min([s["min"] for s in per_episode], axis=0), "max": np.max([s["max"] for s in per_episode],
                                                                                  axis=0),
           "mean": mean, "std": np.sqrt(np.maximum(second - mean**2, 0.0))}
    out |= {q: weighted(q) for q in QUANTILE_NAMES}
    out["count"] = np.array([int(counts.sum())])
    return out


def jsonable(s: dict[str, np.ndarray]) -> dict[str, list]:
    return {k: v.tolist() for k, v in s.items()}
