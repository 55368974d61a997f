"""``genima export lerobot``: an episode store as a LeRobotDataset v3 folder (layout: :mod:`genima.lerobot.layout`).

The folder is written under a temporary name and renamed when complete, so an interrupted export leaves
nothing half-written. Frames are PNG-encoded (lossless); each data file holds whole episodes and a new one
starts beyond ``data_file_mb``.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np

from genima.data.schema import EpisodeKey
from genima.data.spread import spread
from genima.data.store import EpisodeStore
from genima.fileio import atomic_path, write_json
from genima.lerobot import layout
from genima.lerobot.config import ExportLerobotConfig
from genima.lerobot.layout import ACTION, EXTRA, STATE, LerobotFormatError, image_key
from genima.log import get_logger, progress

log = get_logger("genima.lerobot")

#: frames per episode whose pixels enter the image statistics (LeRobot samples them too)
IMAGE_STATS_FRAMES = 100
JOINT_NAMES = [f"joint_{i}" for i in range(1, 8)]


def _png(image: np.ndarray) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(image).save(buf, format="PNG")
    return buf.getvalue()


def _features(views: list[str], arrays: dict[str, np.ndarray], static: set[str]) -> dict[str, dict[str, Any]]:
    """LeRobot's features of an episode with ``arrays`` (one episode's, to read shapes and dtypes from), of which
    ``static`` are per episode, not per step (each frame gets a copy)."""
    h, w = arrays["rgb"].shape[2:4]
    features: dict[str, dict[str, Any]] = {
        image_key(v): {"dtype": "image", "shape": [int(h), int(w), 3], "names": ["height", "width", "channels"]}
        for v in views}
    features[STATE] = {"dtype": "float32", "shape": [8], "names": [*JOINT_NAMES, "gripper_open"]}
    if "actions" in arrays:
        features[ACTION] = {"dtype": "float32", "shape": [8], "names": [*JOINT_NAMES, "gripper_command"]}
    for name, a in arrays.items():
        if name != "rgb":
            shape = list(a.shape) if name in static else list(a.shape[1:])
            features[EXTRA + name] = {"dtype": str(a.dtype), "shape": shape or [1], "names": None}
    return features | layout.INDEX_FEATURES


def _frames(arrays: dict[str, np.ndarray], static: set[str], views: list[str], features: dict[str, Any],
            episode: int, first: int, task_index: int) -> dict[str, list]:
    """The data rows of one episode, column by column."""
    T = arrays["rgb"].shape[0]
    cols: dict[str, list] = {image_key(v): [{"bytes": _png(arrays["rgb"][t, i]), "path": None} for t in range(T)]
                             for i, v in enumerate(views)}
    state = np.concatenate([arrays["joint_positions"], arrays["gripper_open"][:, None]], axis=1)
    cols[STATE] = list(state.astype(np.float32))
    if ACTION in features:
        cols[ACTION] = list(arrays["actions"].astype(np.float32))
    for name, a in arrays.items():
        key = EXTRA + name
        if key not in features:
            continue
        per_step = np.broadcast_to(a, (T, *a.shape)) if name in static else a
        cols[key] = [x.item() if x.ndim == 0 else x for x in per_step]
    cols["frame_index"] = list(range(T))
    cols["episode_index"] = [episode] * T
    cols["index"] = list(range(first, first + T))
    cols["task_index"] = [task_index] * T
    return cols


def _episode_stats(cols: dict[str, list], rgb: np.ndarray, views: list[str],
                   features: dict[str, Any]) -> dict[str, dict[str, np.ndarray]]:
    """LeRobot's per-episode statistics; the images' from ``rgb`` (T, V, H, W, 3) at up to
    :data:`IMAGE_STATS_FRAMES` frames spread over the episode."""
    picked = spread(range(len(rgb)), IMAGE_STATS_FRAMES)
    out = {image_key(v): layout.stats(rgb[picked, i], image=True) for i, v in enumerate(views)}
    return out | {k: layout.stats(np.asarray(cols[k])) for k, ft in features.items() if ft["dtype"] != "image"}


def _write_data(path: Path, rows: dict[str, list], features: dict[str, Any]) -> None:
    import datasets

    path.parent.mkdir(parents=True, exist_ok=True)
    ds = datasets.Dataset.from_dict(rows, features=layout.hf_features(features))
    ds.to_parquet(str(path))


def export(cfg: ExportLerobotConfig) -> Path:
    """Write the LeRobotDataset; returns its root."""
    layout.require_libraries()
    import pandas as pd

    store = EpisodeStore(cfg.demos)
    out = Path(cfg.out_dir)
    if out.exists():
        raise LerobotFormatError(f"{out} exists; remove it or choose another out_dir")
    unknown = sorted(set(cfg.tasks) - set(store.tasks()))
    if unknown:
        raise LerobotFormatError(f"{cfg.demos}: no task(s) {unknown}; it has {store.tasks()}")
    keys: list[EpisodeKey] = [k for k in store if not cfg.tasks or k.task in cfg.tasks]
    if not keys:
        raise LerobotFormatError(f"{cfg.demos}: no episodes to export")
    views = list(store.info.view_order)
    fps = int(store.info.fps)
    limit = cfg.data_file_mb * 1024 * 1024
    tasks: dict[str, int] = {}
    features: dict[str, Any] | None = None
    rows: dict[str, list] = {}
    episodes: list[dict[str, Any]] = []
    ep_stats: list[dict[str, dict[str, np.ndarray]]] = []
    genima_episodes = []
    first, file_no, file_bytes = 0, 0, 0
    with atomic_path(out) as tmp:
        def flush() -> None:
            nonlocal rows, file_no, file_bytes
            if rows:
                chunk, file = layout.chunk_file(file_no)
                _write_data(tmp / layout.DATA_PATTERN.format(chunk_index=chunk, file_index=file), rows, features)
                rows, file_no, file_bytes = {}, file_no + 1, 0

        for e, key in enumerate(progress(keys, desc="export lerobot", unit="ep")):
            with store.open(key) as reader:
                meta, arrays = reader.meta, reader.read_all()
                static = {n for n in reader.names() if not reader[n].attrs.get("per_step", True)}
            if "joint_positions" not in arrays or "gripper_open" not in arrays or "rgb" not in arrays:
                raise LerobotFormatError(f"{cfg.demos}: episode {key} has no rgb, joint_positions or gripper_open")
            if features is None:
                features, static_arrays = _features(views, arrays, static), sorted(static)
            task = str(meta.get("goal") or key.task.replace("_", " "))
            task_index = tasks.setdefault(task, len(tasks))
            cols = _frames(arrays, static, views, features, e, first, task_index)
            T = len(cols["index"])
            cols["timestamp"] = [np.float32(t / fps) for t in range(T)]
            ep_stats.append(_episode_stats(cols, arrays["rgb"], views, features))
            chunk, file = layout.chunk_file(file_no)
            episodes.append({"episode_index": e, "tasks": [task], "length": T, "data/chunk_index": chunk,
                             "data/file_index": file, "dataset_from_index": first, "dataset_to_index": first + T,
                             **{f"stats/{f}/{s}": v.tolist() for f, st in ep_stats[-1].items() for s, v in st.items()},
                             "meta/episodes/chunk_index": 0, "meta/episodes/file_index": 0})
            genima_episodes.append({"episode_index": e, "key": str(key), "meta": meta})
            for name, values in cols.items():
                rows.setdefault(name, []).extend(values)
            file_bytes += sum(len(c["bytes"]) for v in views for c in cols[image_key(v)])
            first += T
            if file_bytes >= limit:
                flush()
        flush()
        assert features is not None
        (tmp / layout.EPISODES_PATTERN.format(chunk_index=0, file_index=0)).parent.mkdir(parents=True)
        pd.DataFrame(episodes).to_parquet(tmp / layout.EPISODES_PATTERN.format(chunk_index=0, file_index=0))
        pd.DataFrame({"task_index": list(tasks.values())}, index=pd.Index(list(tasks), name="task")).to_parquet(
            tmp / layout.TASKS)
        write_json(tmp / layout.STATS, {f: layout.jsonable(layout.pool([s[f] for s in ep_stats])) for f in features})
        write_json(tmp / layout.INFO, {
            "codebase_version": layout.CODEBASE_VERSION, "fps": fps, "features": features,
            "total_episodes": len(episodes), "total_frames": first, "total_tasks": len(tasks),
            "chunks_size": layout.CHUNKS_SIZE, "data_files_size_in_mb": max(1, round(cfg.data_file_mb)),
            "video_files_size_in_mb": layout.VIDEO_FILE_MB, "data_path": layout.DATA_PATTERN, "video_path": None,
            "robot_type": cfg.robot_type,
            "splits": {"train": f"0:{len(episodes)}"}})
        write_json(tmp / layout.GENIMA, {"repo_id": cfg.repo_id or f"genima/{Path(cfg.demos).name}",
                                         "dataset": store.info.to_dict(), "static_arrays": static_arrays,
                                         "episodes": genima_episodes})
    log.info(f"exported {len(episodes)} episodes, {first} frames, {len(tasks)} tasks into {out}")
    return out


def run(cfg: ExportLerobotConfig) -> int:
    export(cfg)
    return 0
