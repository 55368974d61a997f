"""Training pairs for the diffusion agent, read from the render stage's EpisodeStores.

``genima render`` writes ``OUT/diffusion/`` (kind ``diffusion_pairs``: target = observation with the spheres of
step t+K) and ``OUT/susie/`` (kind ``susie_pairs``: target = the observation at t+K). One item is one step of
one episode. Held-out episodes for validation and ``genima eval targets`` are the last
``episodes_per_task`` episodes of each task by index (:func:`split_keys`), so both agree without a split file.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.utils.data import Dataset
from torchvision import tv_tensors
from torchvision.transforms import v2

from genima.constants import VIEW_ORDER
from genima.data.schema import EpisodeKey, SchemaError
from genima.data.spread import spread
from genima.data.store import EpisodeReader, EpisodeStore
from genima.training.sampling import draw_randomness

#: Store sub-folder and dataset kind per ``diffusion.target``.
TARGET_STORES: dict[str, tuple[str, str]] = {"spheres": ("diffusion", "diffusion_pairs"),
                                             "susie": ("susie", "susie_pairs")}
#: A pixel counts as changed (sphere / moved object) when a channel differs by more than this (uint8).
CHANGED_THRESHOLD = 12


def open_pairs(data: str | Path, target: str) -> EpisodeStore:
    """The pairs store for ``target`` under a render output folder (or the store folder itself)."""
    sub, kind = TARGET_STORES[target]
    root = Path(data)
    path = root / sub if (root / sub / "dataset.json").is_file() else root
    if not (path / "dataset.json").is_file():
        raise FileNotFoundError(f"{root}: no '{sub}/' dataset from `genima render` (diffusion.target={target}); "
                                f"run `genima render out_dir={root}` first")
    store = EpisodeStore(path)
    if store.info.kind != kind:
        raise SchemaError(f"{path}/dataset.json: kind '{store.info.kind}', expected '{kind}' for "
                          f"diffusion.target={target}")
    if len(store) == 0:
        raise SchemaError(f"{path}: no episodes")
    return store


def view_size(store: EpisodeStore) -> int:
    s = store.info.extra.get("view_size")
    if not s:
        raise SchemaError(f"{store.root}/dataset.json: extra.view_size missing (written by `genima render`)")
    return int(s)


def split_keys(store: EpisodeStore, episodes_per_task: int) -> tuple[list[EpisodeKey], list[EpisodeKey]]:
    """(train, held-out): the last ``episodes_per_task`` episodes of every task are held out; a task with
    too few episodes keeps at least one for training."""
    train: list[EpisodeKey] = []
    held: list[EpisodeKey] = []
    for task in store.tasks():
        keys = store.keys(task)
        n = min(episodes_per_task, len(keys) - 1)
        train += keys[: len(keys) - n] if n > 0 else keys
        held += keys[len(keys) - n:] if n > 0 else []
    return train, held


@dataclass
class Frame:
    key: EpisodeKey
    step: int


class DiffusionPairs(Dataset):
    """(observation, target) pairs of the given episodes, as float tensors in [-1, 1].

    A tiled store (``render.tiled=true``, paper §2.1) gives one (3, 2s, 2s) image per frame: the model draws all
    four views in one generation. An untiled store (the paper's "tiling" ablation, Fig. 4) gives the four views
    of a frame as (V, 3, s, s): the model generates each view on its own (:func:`flatten_views`).

    Augmentations (paper appendix): colour jitter on the conditioning image only, and one random crop
    (edge-padded by ``crop_padding`` pixels, then cropped back to size) applied identically to both images
    (and to all four views of an untiled frame).
    """

    def __init__(self, store: EpisodeStore, keys: Sequence[EpisodeKey], color_jitter: Sequence[float] = (0, 0, 0, 0),
                 crop_padding: int = 0, frames: Sequence[Frame] | None = None):
        self.store = store
        self.keys = list(keys)
        self.tiled = bool(store.info.extra.get("tiled", True))
        self.view_size = view_size(store)
        #: the side of the images the model generates: the tiled frame, or one view
        self.size = 2 * self.view_size if self.tiled else self.view_size
        if frames is None:
            frames = []
            for key in self.keys:
                with store.open(key) as r:
                    frames += [Frame(key, t) for t in range(r.num_steps)]
        self.frames = list(frames)
        jitter = [float(x) for x in color_jitter]
        self.jitter = v2.ColorJitter(*jitter) if any(jitter) else None
        self.crop = v2.RandomCrop(self.size, padding=crop_padding, padding_mode="edge") if crop_padding else None
        self._readers: dict[EpisodeKey, EpisodeReader] = {}

    def __len__(self) -> int:
        return len(self.frames)

    def _reader(self, key: EpisodeKey) -> EpisodeReader:
        r = self._readers.get(key)
        if r is None:
            if len(self._readers) > 64:
                for old in self._readers.values():
                    old.close()
                self._readers.clear()
            r = self._readers[key] = self.store.open(key)
        return r

    def __getstate__(self) -> dict[str, Any]:  # h5py handles do not cross process boundaries
        return {**self.__dict__, "_readers": {}}

    def _image(self, r: EpisodeReader, name: str, t: int) -> torch.Tensor:
        """(3, 2s, 2s) uint8 of a tiled store, (V, 3, s, s) of an untiled one."""
        img = r[name][t]
        want = (self.size, self.size, 3) if self.tiled else (len(VIEW_ORDER), self.size, self.size, 3)
        if img.shape != want:
            raise SchemaError(f"episode {r.key} ({r.path}), array '{name}': image shape {img.shape}, expected "
                              f"{want} from dataset.json view_size and tiled")
        return torch.from_numpy(np.ascontiguousarray(img)).movedim(-1, -3)

    def __getitem__(self, key: int) -> dict[str, Any]:
        """``key``: an index, or a :class:`~genima.training.sampling.Draw` (an index that also seeds this
        pair's augmentation)."""
        f = self.frames[int(key)]
        r = self._reader(f.key)
        if "prompt" not in r.meta:
            raise SchemaError(f"episode {f.key} ({r.path}): meta has no 'prompt'")
        obs = self._image(r, "observation", f.step)
        tgt = self._image(r, "target", f.step)
        with draw_randomness(key):
            if self.crop is not None:  # one set of crop parameters for both (marked as images: v2 would pass a
                # second plain tensor through uncropped)
                obs, tgt = (x.as_subclass(torch.Tensor)
                            for x in self.crop(tv_tensors.Image(obs), tv_tensors.Image(tgt)))
            changed = ((obs.int() - tgt.int()).abs().amax(-3, keepdim=True) > CHANGED_THRESHOLD).float()
            if self.jitter is not None:
                obs = self.jitter(obs)
        item = {
            "observation": obs.float() / 127.5 - 1, "target": tgt.float() / 127.5 - 1, "changed": changed,
            "prompt": str(r.meta["prompt"]), "episode": str(f.key), "step": f.step,
        }
        if "sphere_uv" in r:
            item["sphere_uv"] = torch.from_numpy(np.asarray(r["sphere_uv"][f.step], dtype=np.float32))
            item["sphere_visible"] = torch.from_numpy(np.asarray(r["sphere_visible"][f.step], dtype=bool))
            item["target_gripper_open"] = int(r["target_gripper_open"][f.step])
        return item


def flatten_views(batch: dict[str, Any]) -> dict[str, Any]:
    """An untiled batch (images (B, V, 3, s, s)) as B*V single-view images, each with its frame's prompt; a tiled
    batch as it is. The model never sees which view an image is, as in the tiled case."""
    obs = batch["observation"]
    if obs.ndim != 5:
        return batch
    views = obs.shape[1]
    flat = dict(batch)
    for name in ("observation", "target", "changed"):
        flat[name] = batch[name].flatten(0, 1)
    flat["prompt"] = [p for p in batch["prompt"] for _ in range(views)]
    return flat


def changed_pixels(observations: np.ndarray) -> np.ndarray:
    """(T - 1,) pixels where each observation differs from the next one by more than
    :data:`CHANGED_THRESHOLD` in some channel; ``observations`` (T, ..., H, W, 3) uint8."""
    obs = np.asarray(observations, dtype=np.int16)
    changed = np.abs(np.diff(obs, axis=0)).max(axis=-1) > CHANGED_THRESHOLD
    return changed.reshape(len(changed), -1).sum(axis=1)


def moving_frames(store: EpisodeStore, keys: Sequence[EpisodeKey], max_changed_pixels: int) -> list[Frame]:
    """The frames of some episodes except those where the robot stands still: a frame whose observation differs from
    the next one's in at most ``max_changed_pixels`` pixels is left out, so of each still run only the last
    frame stays (its target is the furthest ahead of the run)."""
    frames: list[Frame] = []
    for key in keys:
        with store.open(key) as r:
            changed = changed_pixels(r["observation"][:])
        frames += [Frame(key, t) for t in range(len(changed) + 1)
                   if t == len(changed) or changed[t] > max_changed_pixels]
    return frames


def spread_frames(dataset: DiffusionPairs, n: int, seed: int = 0) -> list[Frame]:
    """``n`` frames spread evenly over a dataset's frames (reproducible; used for validation samples)."""
    return spread(dataset.frames, n)


def prompts_of(store: EpisodeStore, keys: Sequence[EpisodeKey]) -> list[str]:
    """The distinct prompts of some episodes, sorted (the pixel backend's prompt vocabulary)."""
    prompts = set()
    for key in keys:
        with store.open(key) as r:
            if "prompt" not in r.meta:
                raise SchemaError(f"episode {key} ({r.path}): meta has no 'prompt'")
            prompts.add(str(r.meta["prompt"]))
    return sorted(prompts)


def check_views(store: EpisodeStore) -> None:
    order = store.info.extra.get("view_order", store.info.view_order)
    if tuple(order) != VIEW_ORDER:
        raise SchemaError(f"{store.root}/dataset.json: view order {order} != {list(VIEW_ORDER)}")
