"""Episode schema, versioned.

A dataset is a folder with ``dataset.json`` and one HDF5 file per episode under
``episodes/<task>/<index>.h5``. Each dataset has a ``kind`` that fixes which arrays every episode holds:

* ``demos`` (written by ``genima collect``): per step ``rgb`` (T, V, H, W, 3) uint8, ``joint_positions``
  (T, 7), ``gripper_open`` (T,) uint8, ``actions`` (T, 8) = joint-position target + gripper command,
  ``link_poses`` (T, L, 4, 4) world poses of :data:`~genima.constants.LINK_NAMES`,
  ``camera_extrinsics`` (T, V, 4, 4) ``T_world_from_camera`` (OpenCV), and ``camera_intrinsics`` (V, 3, 3).
* other kinds (render outputs) declare their own arrays; only the common rules below are checked for them.

Readers refuse a schema version they do not know, with a message that says what to do.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, NamedTuple

import numpy as np

from genima.constants import ACTION_DIM, LINK_NAMES, NUM_JOINTS, VIEW_ORDER
from genima.errors import GenimaError

SCHEMA_VERSION = 1
FORMAT_NAME = "genima-episodes"


class SchemaError(GenimaError, ValueError):
    """Data that does not follow the schema; the message names the dataset, episode and array."""


class EpisodeKey(NamedTuple):
    task: str
    index: int

    def __str__(self) -> str:
        return f"{self.task}/{self.index:06d}"

    @classmethod
    def parse(cls, text: str) -> EpisodeKey:
        task, _, idx = text.rpartition("/")
        if not task or not idx.isdigit():
            raise ValueError(f"not an episode key (task/index): {text!r}")
        return cls(task, int(idx))


@dataclass
class DatasetInfo:
    """Per-dataset metadata stored in ``dataset.json``."""

    kind: str
    fps: int
    view_order: list[str] = field(default_factory=lambda: list(VIEW_ORDER))
    image_size: int = 0
    cameras: list[dict[str, Any]] = field(default_factory=list)  # Camera.to_dict() of the nominal cameras
    link_names: list[str] = field(default_factory=lambda: list(LINK_NAMES))
    extra: dict[str, Any] = field(default_factory=dict)
    #: Zstd level for new episodes: 9 is half the size of .npz at twice its write speed (docs/benchmarks.md)
    compression_level: int = 9
    schema_version: int = SCHEMA_VERSION
    format: str = FORMAT_NAME

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any], source: str) -> DatasetInfo:
        if d.get("format") != FORMAT_NAME:
            raise SchemaError(f"{source}: not a genima dataset (format={d.get('format')!r})")
        version = d.get("schema_version")
        if version != SCHEMA_VERSION:
            raise SchemaError(
                f"{source}: schema version {version} is not supported by this genima (which reads version "
                f"{SCHEMA_VERSION}); re-create the dataset with this version (`genima collect` / `genima render`) "
                "or install the genima version that wrote it"
            )
        known = {f for f in cls.__dataclass_fields__}
        unknown = set(d) - known
        if unknown:
            raise SchemaError(f"{source}: unknown fields {sorted(unknown)}")
        return cls(**d)


@dataclass
class ArraySpec:
    """Expected trailing shape (after the step axis) and dtype of an episode array; ``None`` = any size."""

    dtype: str
    shape: tuple[int | None, ...]
    per_step: bool = True


def demo_arrays(num_views: int, image_size: int, num_links: int) -> dict[str, ArraySpec]:
    """The arrays of a ``demos`` episode."""
    return {
        "rgb": ArraySpec("uint8", (num_views, image_size, image_size, 3)),
        "joint_positions": ArraySpec("float64", (NUM_JOINTS,)),
        "gripper_open": ArraySpec("uint8", ()),
        "actions": ArraySpec("float64", (ACTION_DIM,)),
        "link_poses": ArraySpec("float64", (num_links, 4, 4)),
        "camera_extrinsics": ArraySpec("float64", (num_views, 4, 4)),
        "camera_intrinsics": ArraySpec("float64", (num_views, 3, 3), per_step=False),
    }


#: Metadata every demo episode carries.
DEMO_META_KEYS = ("task", "variation", "goal", "seed", "success", "fps")


@dataclass
class Episode:
    """One demonstration in memory (the Episode contract)."""

    task: str
    variation: int
    goal: str
    seed: int
    success: bool
    fps: int
    rgb: np.ndarray  # (T, V, H, W, 3) uint8
    joint_positions: np.ndarray  # (T, 7)
    gripper_open: np.ndarray  # (T,) uint8
    actions: np.ndarray  # (T, 8)
    link_poses: np.ndarray  # (T, L, 4, 4)
    camera_extrinsics: np.ndarray  # (T, V, 4, 4)
    camera_intrinsics: np.ndarray  # (V, 3, 3)
    extra: dict[str, Any] = field(default_factory=dict)

    ARRAYS = ("rgb", "joint_positions", "gripper_open", "actions", "link_poses", "camera_extrinsics",
              "camera_intrinsics")

    @property
    def num_steps(self) -> int:
        return int(self.rgb.shape[0])

    def meta(self) -> dict[str, Any]:
        return {"task": self.task, "variation": int(self.variation), "goal": self.goal, "seed": int(self.seed),
                "success": bool(self.success), "fps": int(self.fps), "extra": self.extra}

    def arrays(self) -> dict[str, np.ndarray]:
        return {name: getattr(self, name) for name in self.ARRAYS}

    @classmethod
    def from_parts(cls, meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> Episode:
        return cls(task=meta["task"], variation=int(meta["variation"]), goal=meta["goal"], seed=int(meta["seed"]),
                   success=bool(meta["success"]), fps=int(meta["fps"]), extra=dict(meta.get("extra", {})),
                   **{name: arrays[name] for name in cls.ARRAYS})
