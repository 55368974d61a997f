"""Synthetic cameras, link poses and tiny ``demos`` datasets (no simulator), for tests and benchmarks.

The geometry resembles the real set-up: a Panda-sized arm around the origin, a front camera and two
shoulder cameras about a metre away, and a wrist camera that moves with the gripper.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from genima.camera import Camera, intrinsics_from_fovy
from genima.constants import CONTROL_HZ, LINK_NAMES, VIEW_ORDER
from genima.data.schema import DatasetInfo, Episode, EpisodeKey
from genima.data.store import EpisodeStore


def look_at(eye: np.ndarray, target: np.ndarray, up: tuple[float, float, float] = (0.0, 0.0, 1.0)) -> np.ndarray:
    """``T_world_from_camera`` (OpenCV: z forward, y down) of a camera at ``eye`` looking at ``target``."""
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-6:
        x = np.cross(z, [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, eye
    return T


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def arm_poses(phase: float, rng: np.random.Generator | None = None) -> np.ndarray:
    """(L, 4, 4) world poses of LINK_NAMES along a smooth reaching motion (``phase`` in [0, 1])."""
    s = np.sin(np.pi * phase)
    pos = np.array([[0.0, 0.0, 0.333],
                    [0.15 + 0.05 * s, 0.05 * s, 0.62],
                    [0.45 + 0.05 * s, 0.1 * s, 0.55 - 0.05 * s],
                    [0.55 + 0.05 * s, 0.1 * s, 0.35 - 0.1 * s]])
    poses = np.tile(np.eye(4), (len(LINK_NAMES), 1, 1))
    poses[:, :3, 3] = pos
    g = rng or np.random.default_rng(0)
    for i in range(len(LINK_NAMES)):
        poses[i, :3, :3] = random_rotation(g)
    return poses


def rig_cameras(size: int, tcp_pose: np.ndarray, fovy: float = 45.0) -> list[Camera]:
    """The four views in VIEW_ORDER; the wrist camera sits behind and above the TCP, looking at it."""
    K = intrinsics_from_fovy(fovy, size, size)
    tcp = tcp_pose[:3, 3]
    eyes = {"wrist": (tcp + np.array([-0.12, 0.0, 0.16]), tcp + np.array([0.05, 0.0, -0.05])),
            "front": (np.array([1.4, 0.0, 1.0]), np.array([0.3, 0.0, 0.4])),
            "right_shoulder": (np.array([0.6, -0.9, 1.0]), np.array([0.3, 0.0, 0.4])),
            "left_shoulder": (np.array([0.6, 0.9, 1.0]), np.array([0.3, 0.0, 0.4]))}
    return [Camera(name, size, size, K, look_at(*eyes[name])) for name in VIEW_ORDER]


def synthetic_episode(num_steps: int, image_size: int, seed: int, task: str = "reach_target") -> Episode:
    """One episode of smooth synthetic motion with noise images; the gripper closes half-way."""
    g = np.random.default_rng(seed)
    poses = np.stack([arm_poses(t / max(1, num_steps - 1), np.random.default_rng([seed, t]))
                      for t in range(num_steps)])
    cams = [rig_cameras(image_size, poses[t, -1]) for t in range(num_steps)]
    rgb = g.integers(0, 256, size=(num_steps, len(VIEW_ORDER), image_size, image_size, 3), dtype=np.uint8)
    joints = np.cumsum(g.normal(0, 0.01, size=(num_steps, 7)), axis=0)
    grip = (np.arange(num_steps) < num_steps // 2).astype(np.uint8)
    actions = np.concatenate([np.roll(joints, -1, axis=0), grip[:, None].astype(float)], axis=1)
    return Episode(task=task, variation=0, goal=f"{task.replace('_', ' ')} number {seed}", seed=seed, success=True,
                   fps=CONTROL_HZ, rgb=rgb, joint_positions=joints, gripper_open=grip, actions=actions,
                   link_poses=poses, camera_extrinsics=np.stack([[c.T_world_from_camera for c in cs] for cs in cams]),
                   camera_intrinsics=np.stack([c.K for c in cams[0]]))


def write_synthetic_demos(root: str | Path, episodes: int = 2, num_steps: int = 12, image_size: int = 32,
                          task: str = "reach_target", seed: int = 0) -> EpisodeStore:
    """A tiny ``demos`` dataset that follows the collect contract, written with :class:`EpisodeStore`."""
    nominal = rig_cameras(image_size, arm_poses(0.0)[-1])
    info = DatasetInfo(kind="demos", fps=CONTROL_HZ, image_size=image_size, cameras=[c.to_dict() for c in nominal])
    store = EpisodeStore.create(root, info)
    for i in range(episodes):
        store.write_episode(EpisodeKey(task, i), synthetic_episode(num_steps, image_size, seed + i, task))
    return store
