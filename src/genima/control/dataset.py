"""Training samples of the controller: a sliding window over every step of every episode of a
``controller_samples`` store (paper appendix, "Sliding window sampling").

Item ``i`` is (episode, step t): the views of step t (spheres of step min(t+K, T-1) over random backgrounds,
over the observation, or the plain observation, depending on the store), the joint state and gripper of
step t, the goal embedding, and the action chunk t..t+K-1 with its padding mask
(:func:`genima.data.windows.action_chunk`). Views are read one step at a time through the store's reader;
each worker process keeps its own open readers (h5py handles are not shared across processes).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset

from genima.constants import ACTION_DIM, NUM_JOINTS
from genima.control.action_modes import encode
from genima.control.augment import augment_views, build_augment
from genima.control.config import AugmentConfig
from genima.data.schema import EpisodeKey, SchemaError
from genima.data.store import EpisodeReader, EpisodeStore
from genima.data.windows import action_chunk
from genima.training.sampling import draw_randomness

CONTROLLER_KIND = "controller_samples"
REQUIRED_ARRAYS = ("views", "joint_positions", "gripper_open", "actions")


@dataclass(frozen=True)
class EpisodeIndex:
    key: EpisodeKey
    num_steps: int
    goal: str


def open_controller_store(root: str | Path) -> EpisodeStore:
    """Open a ``controller_samples`` store, refusing other kinds with the path in the message."""
    store = EpisodeStore(root)
    if store.info.kind != CONTROLLER_KIND:
        raise SchemaError(f"{store.root}: dataset kind is '{store.info.kind}', expected '{CONTROLLER_KIND}' "
                          "(written by `genima render`)")
    if len(store) == 0:
        raise SchemaError(f"{store.root}: no episodes")
    return store


def index_episodes(store: EpisodeStore, keys: list[EpisodeKey], raw_store: EpisodeStore | None = None,
                   raw_views: Sequence[int] = ()) -> tuple[list[EpisodeIndex], int, int]:
    """Check each episode's arrays, and that ``raw_store`` (the raw observations ``raw_views`` are read from) has
    the episode with as many steps and views of the same size; return the index, the number of views and the
    view size."""
    index, shape = [], None
    present = set(raw_store.keys()) if raw_store is not None else set()
    for key in keys:
        with store.open(key) as r:
            missing = [n for n in REQUIRED_ARRAYS if n not in r]
            if missing:
                raise SchemaError(f"{store.root}: episode {key}: missing arrays {missing}; has {r.names()}")
            views = r["views"]
            if views.ndim != 5 or views.shape[-1] != 3 or views.shape[2] != views.shape[3] or views.dtype != np.uint8:
                raise SchemaError(f"{store.root}: episode {key}: 'views' is {views.dtype}{views.shape}, expected "
                                  "uint8 (T, V, s, s, 3)")
            if shape is not None and views.shape[1:] != shape:
                raise SchemaError(f"{store.root}: episode {key}: views of shape {views.shape[1:]}, other episodes "
                                  f"have {shape}")
            shape = views.shape[1:]
            for name, trail in (("joint_positions", (NUM_JOINTS,)), ("gripper_open", ()), ("actions", (ACTION_DIM,))):
                if r[name].shape != (r.num_steps, *trail):
                    raise SchemaError(f"{store.root}: episode {key}: '{name}' has shape {r[name].shape}, expected "
                                      f"{(r.num_steps, *trail)}")
            goal = r.meta.get("goal")
            if not isinstance(goal, str):
                raise SchemaError(f"{store.root}: episode {key}: meta has no 'goal' text")
            index.append(EpisodeIndex(key, r.num_steps, goal))
            if raw_store is not None and raw_views:
                _check_raw_episode(raw_store, present, key, r.num_steps, views.shape[2], max(raw_views))
    if shape is None:
        raise SchemaError(f"{store.root}: no episodes selected")
    return index, int(shape[0]), int(shape[1])


def _check_raw_episode(raw_store: EpisodeStore, present: set[EpisodeKey], key: EpisodeKey, num_steps: int,
                       view_size: int, last_view: int) -> None:
    if key not in present:
        raise SchemaError(f"{raw_store.root}: no episode {key}, which controller.raw_views reads beside the "
                          "training views (raw_data= must be the render output of the same demonstrations)")
    with raw_store.open(key) as r:
        raw = r["views"].shape
    if raw[0] != num_steps or raw[2] != view_size or last_view >= raw[1]:
        raise SchemaError(f"{raw_store.root}: episode {key}: raw views of shape {tuple(raw)}, expected "
                          f"{num_steps} steps of at least {last_view + 1} views of {view_size}px")


class ControllerDataset(Dataset):
    """Map-style dataset of sliding windows; items are dicts of tensors (see module docstring)."""

    def __init__(self, root: str | Path, keys: list[EpisodeKey], chunk_size: int,
                 goal_embeddings: dict[str, np.ndarray], augment: AugmentConfig | None = None,
                 views: list[int] | None = None, action_mode: str = "absolute",
                 raw_root: str | Path | None = None, raw_views: list[int] | None = None):
        """``views``: positions of the views to keep (``controller.views``), default all of the store's;
        ``action_mode``: how the chunks' actions are expressed (:mod:`genima.control.action_modes`);
        ``raw_views``: positions of the views read from the raw observation store ``raw_root`` (``controller_rgb``,
        the same episodes and steps) and appended after ``views`` (``controller.raw_views``)."""
        self.root = Path(root)
        self.action_mode = action_mode
        store = open_controller_store(self.root)
        self.raw_views = list(raw_views or [])
        self.raw_root = Path(raw_root) if raw_root is not None else None
        if self.raw_views and self.raw_root is None:
            raise ValueError("raw_views need raw_root, the store of the raw observations")
        raw_store = open_controller_store(self.raw_root) if self.raw_views else None
        self.episodes, stored_views, self.view_size = index_episodes(store, keys, raw_store, self.raw_views)
        self.views = list(range(stored_views)) if views is None else list(views)
        if max(self.views) >= stored_views:
            raise SchemaError(f"{self.root}: episodes have {stored_views} views, controller.views needs view "
                              f"{max(self.views)}")
        self.num_views = len(self.views) + len(self.raw_views)
        missing = sorted({e.goal for e in self.episodes} - set(goal_embeddings))
        if missing:
            raise ValueError(f"no language embedding for goals {missing}")
        self.goal_embeddings = {g: np.asarray(v, np.float32) for g, v in goal_embeddings.items()}
        self.chunk_size = chunk_size
        self.augment_cfg = augment
        self.items = np.array([(e, t) for e, ep in enumerate(self.episodes) for t in range(ep.num_steps)],
                              dtype=np.int64).reshape(-1, 2)
        self._reset_worker_state()

    def _reset_worker_state(self) -> None:
        self._pid = os.getpid()
        self._store: EpisodeStore | None = None
        self._readers: dict[int, EpisodeReader] = {}
        self._raw_store: EpisodeStore | None = None
        self._raw_readers: dict[int, EpisodeReader] = {}
        self._arrays: dict[int, dict[str, np.ndarray]] = {}
        self._transform = build_augment(self.augment_cfg, self.view_size) if self.augment_cfg else None

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state.update(_store=None, _readers={}, _raw_store=None, _raw_readers={}, _arrays={}, _transform=None)
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._reset_worker_state()

    def __len__(self) -> int:
        return len(self.items)

    def _episode(self, e: int) -> tuple[EpisodeReader, dict[str, np.ndarray]]:
        if os.getpid() != self._pid:  # forked worker: never use the parent's handles
            self._reset_worker_state()
        if e not in self._readers:
            if self._store is None:
                self._store = EpisodeStore(self.root)
            reader = self._store.open(self.episodes[e].key)
            self._readers[e] = reader
            arrays = {n: reader[n][()] for n in ("joint_positions", "gripper_open", "actions")}
            if self.action_mode == "end_effector":  # a pose per action, computed once per episode
                arrays["poses"] = encode(arrays["actions"], arrays["joint_positions"][0], "end_effector")
            self._arrays[e] = arrays
        return self._readers[e], self._arrays[e]

    def _raw_reader(self, e: int) -> EpisodeReader:
        if e not in self._raw_readers:
            if self._raw_store is None:
                self._raw_store = EpisodeStore(self.raw_root)
            self._raw_readers[e] = self._raw_store.open(self.episodes[e].key)
        return self._raw_readers[e]

    def __getitem__(self, key: int) -> dict[str, torch.Tensor]:
        """``key``: an index, or a :class:`~genima.training.sampling.Draw` (an index that also seeds this
        sample's augmentation)."""
        e, t = (int(x) for x in self.items[int(key)])
        reader, arrays = self._episode(e)
        views = reader["views"][t][self.views]
        if self.raw_views:
            views = np.concatenate([views, self._raw_reader(e)["views"][t][self.raw_views]])
        views = torch.from_numpy(views).permute(0, 3, 1, 2).float().div_(255.0)
        with draw_randomness(key):
            views = augment_views(views, self._transform)
        if self.action_mode == "end_effector":
            chunk, mask = action_chunk(arrays["poses"], t, self.chunk_size)
        else:
            chunk, mask = action_chunk(arrays["actions"], t, self.chunk_size)
            chunk = encode(chunk, arrays["joint_positions"][t], self.action_mode)
        return {
            "views": views,
            "joints": torch.from_numpy(arrays["joint_positions"][t].astype(np.float32)),
            "gripper": torch.tensor(float(arrays["gripper_open"][t]), dtype=torch.float32),
            "language": torch.from_numpy(self.goal_embeddings[self.episodes[e].goal]),
            "actions": torch.from_numpy(chunk.astype(np.float32)),
            "mask": torch.from_numpy(mask),
        }

    def close(self) -> None:
        for r in (*self._readers.values(), *self._raw_readers.values()):
            r.close()
        self._readers.clear()
        self._raw_readers.clear()
