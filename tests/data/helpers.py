"""Tiny demo datasets written with the real store (no simulator needed)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from genima.camera import Camera, intrinsics_from_fovy
from genima.constants import ACTION_DIM, LINK_NAMES, NUM_JOINTS, VIEW_ORDER
from genima.data.schema import DatasetInfo, Episode, EpisodeKey
from genima.data.store import EpisodeStore


def make_episode(task: str = "open_drawer", steps: int = 6, size: int = 32, seed: int = 0) -> Episode:
    rng = np.random.default_rng(seed)
    V, L = len(VIEW_ORDER), len(LINK_NAMES)
    # structured images compress like renders do (flat regions), plus a little noise
    rgb = np.zeros((steps, V, size, size, 3), np.uint8)
    rgb[..., 0] = np.linspace(0, 255, size, dtype=np.uint8)[None, None, None, :]
    rgb[:, :, size // 2:, :, 1] = 120
    rgb += rng.integers(0, 4, rgb.shape, dtype=np.uint8)
    poses = np.tile(np.eye(4), (steps, L, 1, 1))
    poses[..., :3, 3] = rng.normal(size=(steps, L, 3))
    return Episode(task=task, variation=0, goal=f"{task.replace('_', ' ')}", seed=seed, success=True, fps=20,
                   rgb=rgb, joint_positions=rng.normal(size=(steps, NUM_JOINTS)),
                   gripper_open=rng.integers(0, 2, steps).astype(np.uint8),
                   actions=rng.normal(size=(steps, ACTION_DIM)), link_poses=poses,
                   camera_extrinsics=np.tile(np.eye(4), (steps, V, 1, 1)),
                   camera_intrinsics=np.stack([intrinsics_from_fovy(45, size, size)] * V))


def make_demos(root: Path, tasks: tuple[str, ...] = ("open_drawer",), episodes: int = 2, steps: int = 6,
               size: int = 32) -> EpisodeStore:
    cams = [Camera(v, size, size, intrinsics_from_fovy(45, size, size), np.eye(4)).to_dict() for v in VIEW_ORDER]
    store = EpisodeStore.create(root, DatasetInfo(kind="demos", fps=20, image_size=size, cameras=cams))
    for task in tasks:
        for i in range(episodes):
            store.write_episode(EpisodeKey(task, i), make_episode(task, steps, size, seed=i))
    return store
