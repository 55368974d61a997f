"""Small rigid-transform helpers (numpy, world frame, quaternions w-x-y-z as in MuJoCo)."""

from __future__ import annotations

import numpy as np


def quat_to_mat(q: np.ndarray) -> np.ndarray:
    w, x, y, z = np.asarray(q, dtype=np.float64) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def mat_to_quat(R: np.ndarray) -> np.ndarray:
    import mujoco

    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=np.float64).reshape(9))
    return q


def yaw_quat(yaw: float) -> np.ndarray:
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def rot_z(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def frame_from_axes(x: np.ndarray | None = None, y: np.ndarray | None = None,
                    z: np.ndarray | None = None) -> np.ndarray:
    """A rotation matrix from two of its columns (the third completes a right-handed frame)."""
    if z is not None and y is not None:
        z = z / np.linalg.norm(z)
        x = np.cross(y, z)
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
    elif z is not None and x is not None:
        z = z / np.linalg.norm(z)
        y = np.cross(z, x)
        y /= np.linalg.norm(y)
        x = np.cross(y, z)
    elif x is not None and y is not None:
        x = x / np.linalg.norm(x)
        z = np.cross(x, y)
        z /= np.linalg.norm(z)
        y = np.cross(z, x)
    else:
        raise ValueError("give two of x, y, z")
    return np.stack([x, y, z], axis=1)


def pose(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def lookat_mujoco_quat(eye: np.ndarray, target: np.ndarray, up: np.ndarray | None = None) -> np.ndarray:
    """Quaternion of a MuJoCo camera at ``eye`` looking at ``target`` (MuJoCo cameras look along -z, y up)."""
    up = np.array([0.0, 0.0, 1.0]) if up is None else np.asarray(up, float)
    forward = np.asarray(target, float) - np.asarray(eye, float)
    forward /= np.linalg.norm(forward)
    x = np.cross(forward, up)
    if np.linalg.norm(x) < 1e-9:
        x = np.cross(forward, np.array([1.0, 0.0, 0.0]))
    x /= np.linalg.norm(x)
    y = np.cross(x, forward)
    R = np.stack([x, y, -forward], axis=1)
    return mat_to_quat(R)


#: OpenCV camera axes expressed in a MuJoCo camera frame (x right, y down, z forward vs. x right, y up, -z).
MUJOCO_TO_OPENCV = np.diag([1.0, -1.0, -1.0])
