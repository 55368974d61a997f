"""What the controller's seven arm numbers mean: the action mode (paper §4.3, Fig. 4, "action mode").

An action is 7 arm numbers and the gripper (open 1 / closed 0), in every mode:

* ``absolute`` (the paper's, and ours by default): the target joint positions.
* ``delta``: each step's change of the target joints, the first from the current joints. Executing a chunk
  sums them up, so an error in one step stays in all that follow (the paper: "delta action-modes accumulate
  errors").
* ``end_effector``: the target pose of the tool centre point: position (m, 3) and orientation as a unit
  quaternion (x, y, z, w; 4), on the hemisphere of the ready pose's so that it is continuous over the tasks'
  motions. Executed through inverse kinematics (:func:`solve_ik`), from the current joints along the chunk.

Keeping 7 + 1 numbers in every mode keeps one policy shape and one normalisation (docs/decisions.md).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.spatial.transform import Rotation

from genima.constants import NUM_JOINTS

ACTION_MODES: tuple[str, ...] = ("absolute", "delta", "end_effector")
#: metres of position error that weigh like one radian of orientation error in the IK
ORIENTATION_WEIGHT_M = 0.1


@lru_cache(maxsize=1)
def _kinematics():
    from genima.sim.kinematics import PandaKinematics

    return PandaKinematics()


@lru_cache(maxsize=1)
def _reference_quaternion() -> np.ndarray:
    from genima.sim.robot import HOME_QPOS

    return Rotation.from_matrix(tcp_poses(HOME_QPOS[None])[0, :3, :3]).as_quat()


def tcp_poses(joints: np.ndarray) -> np.ndarray:
    """World poses (N, 4, 4) of the tool centre point for joint positions (N, 7)."""
    return _kinematics().link_poses(np.asarray(joints, np.float64))[:, -1]


def pose_vectors(joints: np.ndarray) -> np.ndarray:
    """(N, 7) TCP position + quaternion on the ready pose's hemisphere for joint positions (N, 7)."""
    poses = tcp_poses(joints)
    quats = Rotation.from_matrix(poses[:, :3, :3]).as_quat()
    quats *= np.where(quats @ _reference_quaternion() < 0, -1.0, 1.0)[:, None]
    return np.concatenate([poses[:, :3, 3], quats], axis=1)


def encode(actions: np.ndarray, joints: np.ndarray, mode: str) -> np.ndarray:
    """A chunk of absolute actions (K, 8) taken from joint positions ``joints`` (7,), in ``mode``."""
    actions = np.asarray(actions, np.float64)
    if mode == "absolute":
        return actions.copy()
    arm = actions[:, :NUM_JOINTS]
    if mode == "delta":
        arm = np.diff(np.concatenate([np.asarray(joints, np.float64)[None], arm]), axis=0)
    elif mode == "end_effector":
        arm = pose_vectors(arm)
    else:
        raise ValueError(f"unknown action mode {mode!r}; known: {list(ACTION_MODES)}")
    return np.concatenate([arm, actions[:, NUM_JOINTS:]], axis=1)


def decode(encoded: np.ndarray, joints: np.ndarray, mode: str) -> np.ndarray:
    """The absolute actions (K, 8) of a chunk in ``mode`` (:func:`encode`'s inverse; ``end_effector`` through
    :func:`solve_ik`), executed from joint positions ``joints`` (7,)."""
    encoded = np.asarray(encoded, np.float64)
    if mode == "absolute":
        return encoded.copy()
    if mode == "delta":
        arm = np.asarray(joints, np.float64)[None] + np.cumsum(encoded[:, :NUM_JOINTS], axis=0)
    elif mode == "end_effector":
        arm = solve_ik(encoded[:, :NUM_JOINTS], joints)
    else:
        raise ValueError(f"unknown action mode {mode!r}; known: {list(ACTION_MODES)}")
    return np.concatenate([arm, encoded[:, NUM_JOINTS:]], axis=1)


def solve_ik(targets: np.ndarray, joints: np.ndarray, iterations: int = 30, damping: float = 0.05,
             tolerance: float = 1e-4) -> np.ndarray:
    """Joint positions (K, 7) reaching each TCP target (K, 7: position + quaternion) in turn, each solve started
    from the previous one (the first from ``joints``): damped least squares on a finite-difference Jacobian,
    kept inside the joint limits."""
    from genima.sim.robot import JOINT_LOWER, JOINT_UPPER

    def residual(target: np.ndarray, poses: np.ndarray) -> np.ndarray:
        """(N, 6) position and weighted rotation-vector error of TCP poses (N, 4, 4) against ``target``."""
        want = Rotation.from_quat(target[3:] / max(np.linalg.norm(target[3:]), 1e-9))
        rot = (want * Rotation.from_matrix(poses[:, :3, :3]).inv()).as_rotvec()
        return np.concatenate([target[:3] - poses[:, :3, 3], ORIENTATION_WEIGHT_M * rot], axis=1)

    q = np.clip(np.asarray(joints, np.float64), JOINT_LOWER, JOINT_UPPER)
    out = np.empty((len(targets), NUM_JOINTS))
    eps = 1e-6
    for k, target in enumerate(np.asarray(targets, np.float64)):
        for _ in range(iterations):
            errors = residual(target, tcp_poses(np.vstack([q, q + eps * np.eye(NUM_JOINTS)])))
            err = errors[0]
            if np.linalg.norm(err) < tolerance:
                break
            jac = (err[None] - errors[1:]).T / eps  # d(pose)/dq, (6, 7)
            step = jac.T @ np.linalg.solve(jac @ jac.T + damping ** 2 * np.eye(6), err)
            q = np.clip(q + step, JOINT_LOWER, JOINT_UPPER)
        out[k] = q
    return out
