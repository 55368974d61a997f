"""``genima import lerobot``: a LeRobotDataset v3 folder into an episode store (layout:
:mod:`genima.lerobot.layout`).

A dataset genima exported (it has ``meta/genima.json``) comes back exactly: the same store kind, dataset info,
episode keys, metadata and arrays, bit for bit. Any other dataset, another lab's recording, comes in as a
``recorded_demos`` store (:mod:`genima.rig.recording`): four views from ``image_keys``, the joints and the
gripper from the state, the commanded actions, the task string as the goal; its cameras and link poses come
from the rig's calibration file when ``genima render calibration=...`` draws the targets. Frames must be stored
as images (PNG or JPEG); LeRobot's mp4 videos are refused by name.

The store is written under a temporary name and renamed when complete.
"""

from __future__ import annotations

import io
import re
from pathlib import Path
from typing import Any

import numpy as np

from genima.constants import VIEW_ORDER
from genima.data.schema import DatasetInfo, EpisodeKey
from genima.data.store import EpisodeStore
from genima.fileio import atomic_path, read_json
from genima.lerobot import layout
from genima.lerobot.config import ImportLerobotConfig
from genima.lerobot.layout import EXTRA, LerobotFormatError, image_key
from genima.log import get_logger, progress
from genima.rig.recording import create_recording, write_demo

log = get_logger("genima.lerobot")


def _episodes(root: Path) -> list[dict[str, Any]]:
    import pandas as pd

    files = sorted((root / "meta" / "episodes").glob("chunk-*/file-*.parquet"))
    if not files:
        raise LerobotFormatError(f"{root}: no episode metadata (meta/episodes/chunk-*/file-*.parquet)")
    cols = ["episode_index", "tasks", "length", "data/chunk_index", "data/file_index", "dataset_from_index",
            "dataset_to_index"]
    frames = []
    for f in files:
        df = pd.read_parquet(f)
        missing = [c for c in cols if c not in df.columns]
        if missing:
            raise LerobotFormatError(f"{f}: no column(s) {missing}")
        frames.append(df[cols])
    return pd.concat(frames).sort_values("episode_index").to_dict("records")


def _decode(cell: Any, where: str) -> np.ndarray:
    from PIL import Image

    if not isinstance(cell, dict) or not cell.get("bytes"):
        raise LerobotFormatError(f"{where}: an image cell without bytes")
    return np.asarray(Image.open(io.BytesIO(cell["bytes"])).convert("RGB"))


def _views(cols: dict[str, list], keys: list[str], where: str) -> np.ndarray:
    """The frames of the image columns ``keys``, decoded, as (T, V, H, W, 3) uint8."""
    return np.stack([np.stack([_decode(c, where) for c in cols[k]]) for k in keys], axis=1)


class _DataFiles:
    """The data parquet files, each read once while its episodes are imported."""

    def __init__(self, root: Path, info: dict[str, Any]):
        self.root, self.pattern = root, info["data_path"]
        self._key: tuple[int, int] | None = None
        self._table: Any = None

    def rows(self, ep: dict[str, Any], columns: list[str]) -> dict[str, list]:
        import pyarrow.parquet as pq

        key = (int(ep["data/chunk_index"]), int(ep["data/file_index"]))
        if key != self._key:
            path = self.root / self.pattern.format(chunk_index=key[0], file_index=key[1])
            if not path.is_file():
                raise LerobotFormatError(f"{self.root}: episode {ep['episode_index']}'s data file {path} is missing")
            self._table, self._key = pq.read_table(path), key
        t = self._table
        missing = [c for c in columns if c not in t.column_names]
        if missing:
            raise LerobotFormatError(f"{self.root}: data file {key} has no column(s) {missing}")
        index = np.asarray(t.column("index"))
        picked = np.flatnonzero((index >= ep["dataset_from_index"]) & (index < ep["dataset_to_index"]))
        sub = t.take(picked)
        order = np.argsort(np.asarray(sub.column("frame_index")), kind="stable")
        sub = sub.take(order)
        if sub.num_rows != ep["length"]:
            raise LerobotFormatError(f"{self.root}: episode {ep['episode_index']} has {sub.num_rows} frames in its "
                                     f"data file, its metadata says {ep['length']}")
        return {c: sub.column(c).to_pylist() for c in columns}


def _refuse_videos(info: dict[str, Any], keys: list[str], root: Path) -> None:
    for k in keys:
        ft = info["features"].get(k)
        if ft is None:
            raise LerobotFormatError(f"{root / layout.INFO}: no feature '{k}' (it has {sorted(info['features'])})")
        if ft["dtype"] == "video":
            raise LerobotFormatError(f"{root / layout.INFO}: feature '{k}' is stored as mp4 video; this import "
                                     "takes image features only (re-encode it as images with lerobot first)")


def _import_genima(root: Path, info: dict[str, Any], cfg: ImportLerobotConfig) -> EpisodeStore:
    """A genima export, exactly: arrays from the ``genima.*`` features, frames from the images."""
    extra = read_json(root / layout.GENIMA)
    ds_info = DatasetInfo.from_dict(extra["dataset"], f"{root / layout.GENIMA}: dataset")
    views = list(ds_info.view_order)
    _refuse_videos(info, [image_key(v) for v in views], root)
    arrays = {k[len(EXTRA):]: ft for k, ft in info["features"].items() if k.startswith(EXTRA)}
    by_index = {e["episode_index"]: e for e in extra["episodes"]}
    out = Path(cfg.out_dir)
    data = _DataFiles(root, info)
    with atomic_path(out) as tmp:
        store = EpisodeStore.create(tmp, ds_info)
        for ep in progress(_episodes(root), desc="import lerobot", unit="ep"):
            mine = by_index.get(ep["episode_index"])
            if mine is None:
                raise LerobotFormatError(f"{root / layout.GENIMA}: no entry for episode {ep['episode_index']}")
            cols = data.rows(ep, [image_key(v) for v in views] + [EXTRA + n for n in arrays])
            where = f"{root}: episode {ep['episode_index']}"
            per_step = {"rgb": _views(cols, [image_key(v) for v in views], where)}
            static = {}
            for name, ft in arrays.items():
                a = np.asarray(cols[EXTRA + name], dtype=ft["dtype"])
                if name in extra["static_arrays"]:
                    static[name] = a[0]
                else:
                    per_step[name] = a.reshape(len(a), *_shape(ft))
            store.write(EpisodeKey.parse(mine["key"]), mine["meta"], per_step, static)
    return EpisodeStore(out)


def _shape(ft: dict[str, Any]) -> tuple[int, ...]:
    """The per-step shape of a ``genima.*`` feature (a scalar per step is stored with shape [1])."""
    return () if list(ft["shape"]) == [1] else tuple(ft["shape"])


def _task_name(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "_", text.lower()).strip("_") or "task"


def _import_recording(root: Path, info: dict[str, Any], cfg: ImportLerobotConfig) -> EpisodeStore:
    """Another dataset, as a ``recorded_demos`` store."""
    keys = cfg.image_keys or [image_key(v) for v in VIEW_ORDER]
    if len(keys) != len(VIEW_ORDER):
        raise LerobotFormatError(f"image_keys: {len(keys)} given, genima's rigs have {len(VIEW_ORDER)} views "
                                 f"({', '.join(VIEW_ORDER)})")
    _refuse_videos(info, keys, root)
    features = info["features"]
    if cfg.state_key not in features:
        raise LerobotFormatError(f"{root / layout.INFO}: no feature '{cfg.state_key}' (state_key)")
    state_len = int(np.prod(features[cfg.state_key]["shape"]))
    if state_len <= max(6, cfg.gripper_index):
        raise LerobotFormatError(f"{root / layout.INFO}: '{cfg.state_key}' has {state_len} values; it needs the "
                                 f"7 joints and the gripper at gripper_index={cfg.gripper_index}")
    use_actions = cfg.action_key in features and int(np.prod(features[cfg.action_key]["shape"])) == 8
    h, w = features[keys[0]]["shape"][:2]
    out = Path(cfg.out_dir)
    data = _DataFiles(root, info)
    counts: dict[str, int] = {}
    with atomic_path(out) as tmp:
        store = create_recording(tmp, (int(h), int(w)), fps=int(info["fps"]))
        for ep in progress(_episodes(root), desc="import lerobot", unit="ep"):
            cols = data.rows(ep, [*keys, cfg.state_key, *([cfg.action_key] if use_actions else [])])
            where = f"{root}: episode {ep['episode_index']}"
            rgb = _views(cols, keys, where)
            state = np.asarray(cols[cfg.state_key], dtype=np.float64).reshape(len(rgb), -1)
            goal = str(next(iter(ep["tasks"]), ""))
            task = cfg.task or _task_name(goal)
            index = counts.get(task, 0)
            counts[task] = index + 1
            write_demo(store, index, task, goal or task.replace("_", " "), rgb, state[:, :7],
                       (state[:, cfg.gripper_index] > cfg.gripper_open_above).astype(np.uint8),
                       np.asarray(cols[cfg.action_key], dtype=np.float64) if use_actions else None)
    return EpisodeStore(out)


def import_dataset(cfg: ImportLerobotConfig) -> EpisodeStore:
    """Read the LeRobotDataset at ``cfg.dataset`` into a new episode store at ``cfg.out_dir``."""
    layout.require_libraries()
    root = Path(cfg.dataset)
    info = layout.read_info(root)
    if Path(cfg.out_dir).exists():
        raise LerobotFormatError(f"{cfg.out_dir} exists; remove it or choose another out_dir")
    ours = (root / layout.GENIMA).is_file()
    store = (_import_genima if ours else _import_recording)(root, info, cfg)
    log.info(f"imported {len(store)} episodes ({store.info.kind}) from {root} into {cfg.out_dir}")
    return store


def run(cfg: ImportLerobotConfig) -> int:
    import_dataset(cfg)
    return 0
