"""Damped-least-squares inverse kinematics of the TCP on the MuJoCo model (a scratch ``MjData``).

Used only by the scripted experts. Position and orientation error are solved together; a null-space term
pulls towards a rest posture so that consecutive solutions stay on one smooth branch.
"""

from __future__ import annotations

import mujoco
import numpy as np

from genima.sim import robot


class IKFailed(RuntimeError):
    pass


class TcpIK:
    def __init__(self, model: mujoco.MjModel, arm_qpos: np.ndarray, arm_dof: np.ndarray, site: str = "tcp"):
        self.model = model
        self.data = mujoco.MjData(model)
        self.arm_qpos, self.arm_dof = arm_qpos, arm_dof
        self.site = model.site(site).id
        self._jacp = np.zeros((3, model.nv))
        self._jacr = np.zeros((3, model.nv))

    def fk(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self.data.qpos[self.arm_qpos] = q
        mujoco.mj_kinematics(self.model, self.data)
        return self.data.site_xpos[self.site].copy(), self.data.site_xmat[self.site].reshape(3, 3).copy()

    def solve(self, pos: np.ndarray, R: np.ndarray, q_init: np.ndarray, rest: np.ndarray | None = None,
              tol_pos: float = 5e-4, tol_rot: float = 5e-3, iters: int = 200, damping: float = 1e-3,
              null_gain: float = 0.05, accept_pos: float | None = None, accept_rot: float | None = None,
              refine: int = 0) -> np.ndarray:
        """Joint positions that put the TCP at ``pos`` with rotation ``R``; raises :class:`IKFailed`.

        Without convergence to ``tol_*``, the best iterate is still returned if it is within ``accept_*``
        (path following: a few millimetres off is absorbed by the compliant grasp).

        ``refine``: iterations to go on after convergence, moving along the null space towards ``rest`` (the
        TCP pose stays within ``tol_*``) until the null-space step is below 1e-4 rad. Without it the solve
        stops wherever the redundant joints happen to be when the TCP first converges, so the same target
        reached from two starts gives two elbow swivels.
        """
        best_q, best_err = None, np.inf
        refined, stop_at = None, iters + refine  # the last iterate within tolerance, while refining
        q = np.array(q_init, dtype=np.float64)
        rest = robot.HOME_QPOS if rest is None else rest
        err = np.zeros(6)
        for it in range(iters + refine):
            cur_p, cur_R = self.fk(q)
            err[:3] = pos - cur_p
            # rotation error as the axis-angle of R * cur_R^T
            dq_quat = np.zeros(4)
            mujoco.mju_mat2Quat(dq_quat, (R @ cur_R.T).reshape(9))
            mujoco.mju_quat2Vel(err[3:], dq_quat, 1.0)
            ep, er = np.linalg.norm(err[:3]), np.linalg.norm(err[3:])
            within = ep < tol_pos and er < tol_rot
            if within:
                if refine == 0:
                    return q
                if refined is None:
                    stop_at = it + refine
                refined = q.copy()
            if it >= stop_at:
                break
            if accept_pos is not None and ep < accept_pos and er < accept_rot and ep + 0.1 * er < best_err:
                best_q, best_err = q.copy(), ep + 0.1 * er
            mujoco.mj_comPos(self.model, self.data)
            mujoco.mj_jacSite(self.model, self.data, self._jacp, self._jacr, self.site)
            J = np.vstack([self._jacp[:, self.arm_dof], self._jacr[:, self.arm_dof]])
            JJt = J @ J.T + damping * np.eye(6)
            step = J.T @ np.linalg.solve(JJt, err)
            null = (np.eye(len(q)) - np.linalg.pinv(J) @ J) @ (rest - q) * null_gain
            if within and np.linalg.norm(null) < 1e-4:  # refining (refine == 0 returned above)
                break
            step = step + null
            norm = np.linalg.norm(step)
            if norm > 0.3:
                step *= 0.3 / norm
            q = np.clip(q + step, robot.JOINT_LOWER + 1e-3, robot.JOINT_UPPER - 1e-3)
        if refined is not None:
            return refined
        if best_q is not None:
            return best_q
        raise IKFailed(f"IK did not converge: position error {np.linalg.norm(err[:3]):.4f} m, "
                       f"rotation error {np.linalg.norm(err[3:]):.4f} rad")
