"""Episode store: one folder per dataset, one chunked, compressed HDF5 file per episode.

Why HDF5 per episode (docs/decisions.md): each episode file is written under a temporary name and renamed
when complete, so an interrupted writer never leaves half an episode and never touches earlier ones;
appending a dataset is adding files; images are chunked one view and four steps per chunk and compressed with
Zstd, so reading one (episode, step, view) decompresses four images, not the episode; Fletcher-32 checksums per
chunk let ``genima data validate`` find corrupted bytes, and a truncated file fails to open.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import h5py
import hdf5plugin
import numpy as np

from genima.constants import check_view_order
from genima.data.schema import DatasetInfo, Episode, EpisodeKey, SchemaError
from genima.fileio import atomic_path, read_json, write_json
from genima.identity import check_same_run

DATASET_FILE = "dataset.json"
EPISODES_DIR = "episodes"
_TASK_RE = re.compile(r"^[A-Za-z0-9_\-]+$")


def _compression(clevel: int) -> dict[str, Any]:
    return {**hdf5plugin.Zstd(clevel=clevel), "fletcher32": True}


#: Steps of one view per image chunk. Neighbouring frames share most of their pixels, so Zstd compresses four
#: together to about half the size of one per chunk, and writes them faster (docs/benchmarks.md, "store"). A
#: single (step, view) read decompresses the four, still far faster than reading a whole ``.npz``.
IMAGE_CHUNK_STEPS = 4
#: Steps per chunk of the small per-step arrays (joints, actions, poses): one chunk of a few bytes per step
#: would cost more in chunk headers and checksums than its data.
ARRAY_CHUNK_STEPS = 16


def _chunks(name: str, shape: tuple[int, ...]) -> tuple[int, ...]:
    """The chunk shape of a per-step array of step shape ``shape``: images one view and
    :data:`IMAGE_CHUNK_STEPS` steps per chunk (random access to a single view), other arrays
    :data:`ARRAY_CHUNK_STEPS` steps."""
    if len(shape) == 4 and shape[-1] in (3, 4):  # (V, H, W, C) images
        return (IMAGE_CHUNK_STEPS, 1, *shape[1:])
    return (ARRAY_CHUNK_STEPS, *shape)


class EpisodeWriter:
    """Streams the steps of one episode into a temporary file; :meth:`commit` renames it into place.

    Steps are buffered and written in blocks of :attr:`BLOCK` (one resize and one write per array per block, a
    whole number of chunks). Use as a context manager: an exception inside
    the block discards the temporary file, and the dataset keeps only complete episodes.
    """

    BLOCK = 16

    def __init__(self, store: EpisodeStore, key: EpisodeKey, meta: dict[str, Any],
                 static: dict[str, np.ndarray] | None = None):
        self.store, self.key, self.meta = store, key, dict(meta)
        self._clevel = store.info.compression_level
        self._ctx = atomic_path(store.path(key))
        self._tmp = self._ctx.__enter__()
        self._file = h5py.File(self._tmp, "w")
        self._num_steps = 0
        self._datasets: dict[str, h5py.Dataset] = {}
        self._shapes: dict[str, tuple[int, ...]] = {}
        self._buffer: dict[str, list[np.ndarray]] = {}
        for name, arr in (static or {}).items():
            ds = self._file.create_dataset(name, data=np.asarray(arr), **_compression(self._clevel))
            ds.attrs["per_step"] = False

    def append(self, **step: Any) -> None:
        """Add one step: each keyword is one array of this step (all steps must give the same names)."""
        arrays = {name: np.asarray(value) for name, value in step.items()}
        if not self._shapes:
            for name, arr in arrays.items():
                ds = self._file.create_dataset(name, shape=(0, *arr.shape), maxshape=(None, *arr.shape),
                                               dtype=arr.dtype, chunks=_chunks(name, arr.shape),
                                               **_compression(self._clevel))
                ds.attrs["per_step"] = True
                self._datasets[name], self._shapes[name], self._buffer[name] = ds, arr.shape, []
        if arrays.keys() != self._shapes.keys():
            raise SchemaError(f"episode {self.key}: step arrays {sorted(arrays)} differ from the first step's "
                              f"{sorted(self._shapes)}")
        for name, arr in arrays.items():
            if arr.shape != self._shapes[name]:
                raise SchemaError(f"episode {self.key}, array '{name}': step shape {arr.shape} != "
                                  f"{self._shapes[name]}")
        for name, arr in arrays.items():
            self._buffer[name].append(arr)
        self._num_steps += 1
        if self._num_steps % self.BLOCK == 0:
            self._flush()

    def _flush(self) -> None:
        for name, rows in self._buffer.items():
            if not rows:
                continue
            ds = self._datasets[name]
            start = ds.shape[0]
            ds.resize(start + len(rows), axis=0)
            ds[start:] = np.stack(rows)
            rows.clear()

    def extend(self, **arrays: Any) -> None:
        """Add many steps at once (arrays with a leading step axis)."""
        lengths = {len(v) for v in arrays.values()}
        if len(lengths) != 1:
            raise SchemaError(f"episode {self.key}: arrays of different lengths {lengths}")
        for t in range(lengths.pop()):
            self.append(**{k: v[t] for k, v in arrays.items()})

    def commit(self) -> Path:
        if self._num_steps == 0:
            self.abort()
            raise SchemaError(f"episode {self.key}: no steps written")
        self._flush()
        self._file.attrs["meta"] = json.dumps(self.meta)
        self._file.attrs["num_steps"] = self._num_steps
        self._file.attrs["complete"] = True
        self._file.close()
        self._ctx.__exit__(None, None, None)
        return self.store.path(self.key)

    def abort(self) -> None:
        try:
            self._file.close()
        finally:
            if self._tmp.exists():
                self._tmp.unlink()

    def __enter__(self) -> EpisodeWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.commit()
        else:
            self.abort()


class EpisodeReader:
    """Lazy access to one episode file: ``reader["rgb"][t, v]`` reads one chunk, not the episode."""

    def __init__(self, path: Path, key: EpisodeKey):
        self.path, self.key = path, key
        try:
            self._file = h5py.File(path, "r")
        except OSError as exc:
            raise SchemaError(f"episode {key} ({path}): cannot be opened, truncated or corrupted ({exc})") from None
        if not self._file.attrs.get("complete", False):
            self._file.close()
            raise SchemaError(f"episode {key} ({path}): not marked complete")
        self.meta: dict[str, Any] = json.loads(self._file.attrs["meta"])
        self.num_steps = int(self._file.attrs["num_steps"])

    def __getitem__(self, name: str) -> h5py.Dataset:
        if name not in self._file:
            raise SchemaError(f"episode {self.key} ({self.path}): no array '{name}'; has {sorted(self._file)}")
        return self._file[name]

    def __contains__(self, name: str) -> bool:
        return name in self._file

    def names(self) -> list[str]:
        return sorted(self._file)

    def read_all(self) -> dict[str, np.ndarray]:
        return {name: self._file[name][()] for name in self._file}

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> EpisodeReader:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


class EpisodeStore:
    """A dataset of episodes. ``EpisodeStore.create(...)`` makes or appends; ``EpisodeStore(root)`` opens."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        info_path = self.root / DATASET_FILE
        if not info_path.is_file():
            raise FileNotFoundError(f"{self.root}: not a genima dataset (no {DATASET_FILE})")
        self.info = DatasetInfo.from_dict(read_json(info_path), str(info_path))
        check_view_order(self.info.view_order, str(info_path))

    @classmethod
    def create(cls, root: str | Path, info: DatasetInfo) -> EpisodeStore:
        """Create a dataset, or open an existing one for appending if its metadata is compatible."""
        root = Path(root)
        info_path = root / DATASET_FILE
        if info_path.is_file():
            store = cls(root)
            fields = ("kind", "fps", "view_order", "image_size", "link_names")
            mine, theirs = info.to_dict(), store.info.to_dict()
            if check_same_run(root, {k: theirs[k] for k in fields}, {k: mine[k] for k in fields}, "episodes"):
                return store
            return cls.create(root, info)
        (root / EPISODES_DIR).mkdir(parents=True, exist_ok=True)
        write_json(info_path, info.to_dict())
        return cls(root)

    def update_extra(self, **extra: Any) -> None:
        """Merge keys into ``info.extra`` and rewrite ``dataset.json`` atomically."""
        self.info.extra.update(extra)
        write_json(self.root / DATASET_FILE, self.info.to_dict())

    def path(self, key: EpisodeKey) -> Path:
        if not _TASK_RE.match(key.task):
            raise ValueError(f"invalid task name for an episode key: {key.task!r}")
        return self.root / EPISODES_DIR / key.task / f"{key.index:06d}.h5"

    def __contains__(self, key: EpisodeKey) -> bool:
        return self.path(key).is_file()

    def keys(self, task: str | None = None) -> list[EpisodeKey]:
        """Complete episodes (temporary files of interrupted writers are not listed), sorted."""
        base = self.root / EPISODES_DIR
        found = []
        for task_dir in sorted(p for p in base.iterdir() if p.is_dir()) if base.is_dir() else []:
            if task is not None and task_dir.name != task:
                continue
            for f in sorted(task_dir.glob("[0-9]*.h5")):
                found.append(EpisodeKey(task_dir.name, int(f.stem)))
        return found

    def tasks(self) -> list[str]:
        return sorted({k.task for k in self.keys()})

    def identity(self) -> str:
        """SHA-256 (16 hex digits) of the metadata and the episode list. The metadata records what made the
        episodes (the render's and the demonstrations' settings and code, the checkpoint that drew them), so a
        training records this beside its checkpoints and starts afresh, instead of resuming, on other data."""
        text = json.dumps({"info": self.info.to_dict(), "episodes": [str(k) for k in self.keys()]}, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def __len__(self) -> int:
        return len(self.keys())

    def __iter__(self) -> Iterator[EpisodeKey]:
        return iter(self.keys())

    def writer(self, key: EpisodeKey, meta: dict[str, Any],
               static: dict[str, np.ndarray] | None = None) -> EpisodeWriter:
        return EpisodeWriter(self, key, meta, static)

    def write(self, key: EpisodeKey, meta: dict[str, Any], per_step: dict[str, np.ndarray],
              static: dict[str, np.ndarray] | None = None) -> Path:
        """Write a whole episode atomically (arrays with a leading step axis)."""
        with self.writer(key, meta, static) as w:
            w.extend(**per_step)
        return self.path(key)

    def open(self, key: EpisodeKey) -> EpisodeReader:
        path = self.path(key)
        if not path.is_file():
            raise FileNotFoundError(f"{self.root}: episode {key} not found ({path})")
        return EpisodeReader(path, key)

    def read(self, key: EpisodeKey) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        with self.open(key) as r:
            return r.meta, r.read_all()

    # --- the ``demos`` kind -------------------------------------------------------------------------------
    def write_episode(self, key: EpisodeKey, episode: Episode) -> Path:
        arrays = episode.arrays()
        static = {"camera_intrinsics": arrays.pop("camera_intrinsics")}
        return self.write(key, episode.meta(), arrays, static)

    def read_episode(self, key: EpisodeKey) -> Episode:
        meta, arrays = self.read(key)
        try:
            return Episode.from_parts(meta, arrays)
        except KeyError as exc:
            raise SchemaError(f"episode {key} ({self.path(key)}): missing {exc}") from None

    def size_bytes(self) -> int:
        return sum(f.stat().st_size for f in self.root.rglob("*") if f.is_file())


def leftover_temporaries(root: str | Path) -> list[Path]:
    """Temporary files of interrupted writers (safe to delete; never listed as episodes)."""
    return sorted(p for p in Path(root).rglob(".*.tmp-*"))


def remove_leftovers(root: str | Path) -> int:
    n = 0
    for p in leftover_temporaries(root):
        if p.is_file():
            os.unlink(p)
            n += 1
    return n
