"""Random cameras and link poses for renderer tests: close-ups, normal distances and tiny distant spheres."""

from __future__ import annotations

import numpy as np

from genima.camera import Camera, intrinsics_from_fovy
from genima.constants import LINK_NAMES, VIEW_ORDER
from genima.targets.synthetic import look_at, random_rotation


def random_scene(g: np.random.Generator, size: int = 96) -> tuple[list[Camera], np.ndarray, bool]:
    """Four cameras (each at a close, normal or far distance, random field of view) around four links."""
    center = g.uniform(-0.5, 0.5, 3)
    poses = np.tile(np.eye(4), (len(LINK_NAMES), 1, 1))
    for i in range(len(LINK_NAMES)):
        poses[i, :3, 3] = center + g.normal(0, 0.15, 3)
        poses[i, :3, :3] = random_rotation(g)
    cams = []
    for name in VIEW_ORDER:
        dist = [g.uniform(0.08, 0.3), g.uniform(0.5, 2.0), g.uniform(5, 25)][int(g.integers(0, 3))]
        d = g.normal(size=3)
        d /= np.linalg.norm(d)
        K = intrinsics_from_fovy(g.uniform(30, 90), size, size)
        cams.append(Camera(name, size, size, K, look_at(center + dist * d, center + g.normal(0, 0.05 * dist, 3))))
    return cams, poses, bool(g.integers(0, 2))


def single_link_poses(position, rotation=None) -> np.ndarray:
    """Poses with the TCP at ``position`` and the other links far behind the camera rig (not drawn)."""
    poses = np.tile(np.eye(4), (len(LINK_NAMES), 1, 1))
    poses[:, :3, 3] = [0.0, 0.0, -1000.0]
    poses[-1, :3, 3] = position
    if rotation is not None:
        poses[-1, :3, :3] = rotation
    return poses
