"""The simulated world of one task: compiled model, state, 20 Hz position control, instability checks.

Control: the menagerie position actuators (PD with gravity compensation on the arm) track an
absolute joint-position target held for one 50 ms control step (25 physics steps of 2 ms); the gripper
command is open (1) or closed (0).
"""

from __future__ import annotations

import copy
from collections.abc import Callable

import mujoco
import numpy as np

from genima.constants import CONTROL_HZ, NUM_JOINTS
from genima.errors import GenimaError
from genima.sim import robot
from genima.sim.scene import TIMESTEP, build_spec, compile_scene

SUBSTEPS = round(1.0 / (CONTROL_HZ * TIMESTEP))
#: Arm joint speed (rad/s) beyond which we call the simulation unstable (the Panda's limit is ~2.6 rad/s);
#: loose objects may spin fast when dropped, so any other degree of freedom gets ``MAX_QVEL_ANY``.
MAX_QVEL = 50.0
MAX_QVEL_ANY = 1000.0


class SimulationUnstable(GenimaError, RuntimeError):
    """NaN state or exploding velocities; the episode fails with this reason."""


class Physics:
    """Model + data of the scene with one task's objects; joint/body helpers by name."""

    def __init__(self, task, image_size: int):
        spec = build_spec(image_size)
        task.build(spec)
        self.model = compile_scene(spec)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.arm_qpos = np.array([m.joint(j).qposadr[0] for j in robot.ARM_JOINTS])
        self.arm_qvel = np.array([m.joint(j).dofadr[0] for j in robot.ARM_JOINTS])
        self.finger_qpos = np.array([m.joint(j).qposadr[0] for j in robot.FINGER_JOINTS])
        self.arm_ctrl = np.array([m.actuator(f"actuator{i}").id for i in range(1, 8)])
        self.grip_ctrl = m.actuator("actuator8").id
        self.tcp_site = m.site("tcp").id
        self.gripper_command = 1.0
        self.defaults = {name: getattr(m, name).copy() for name in (
            "body_pos", "body_quat", "geom_rgba", "geom_matid", "mat_rgba", "light_pos", "light_dir",
            "light_diffuse", "light_ambient", "light_specular", "cam_pos", "cam_quat", "geom_size", "geom_pos")}
        self.default_headlight = (m.vis.headlight.ambient.copy(), m.vis.headlight.diffuse.copy())

    # --- state ---------------------------------------------------------------------------------------
    def restore_model_defaults(self) -> None:
        for name, arr in self.defaults.items():
            getattr(self.model, name)[:] = arr
        self.model.vis.headlight.ambient[:] = self.default_headlight[0]
        self.model.vis.headlight.diffuse[:] = self.default_headlight[1]

    def reset_robot(self, q: np.ndarray = robot.HOME_QPOS) -> None:
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self.arm_qpos] = q
        self.data.qpos[self.finger_qpos] = robot.FINGER_OPEN
        self.data.ctrl[self.arm_ctrl] = q
        self.gripper_command = 1.0
        self.data.ctrl[self.grip_ctrl] = 255.0

    def forward(self) -> None:
        mujoco.mj_forward(self.model, self.data)

    @property
    def joint_positions(self) -> np.ndarray:
        return self.data.qpos[self.arm_qpos].copy()

    @property
    def finger_width(self) -> float:
        return float(self.data.qpos[self.finger_qpos].sum())

    def tcp_pose(self) -> tuple[np.ndarray, np.ndarray]:
        return self.data.site_xpos[self.tcp_site].copy(), self.data.site_xmat[self.tcp_site].reshape(3, 3).copy()

    def joint_qpos(self, name: str) -> float:
        return float(self.data.qpos[self.model.joint(name).qposadr[0]])

    def set_joint_qpos(self, name: str, value: float) -> None:
        self.data.qpos[self.model.joint(name).qposadr[0]] = value

    def body_pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        b = self.data.body(name)
        return b.xpos.copy(), b.xmat.reshape(3, 3).copy()

    def site_pos(self, name: str) -> np.ndarray:
        return self.data.site(name).xpos.copy()

    def set_body_pose(self, name: str, pos: np.ndarray, quat: np.ndarray | None = None) -> None:
        """Move a body in the model (fixed bodies) — used by tasks at reset, before :meth:`forward`."""
        bid = self.model.body(name).id
        self.model.body_pos[bid] = pos
        if quat is not None:
            self.model.body_quat[bid] = quat

    def set_free_body(self, name: str, pos: np.ndarray, quat: np.ndarray) -> None:
        """Place a body with a free joint (qpos = position + quaternion)."""
        jid = self.model.body(name).jntadr[0]
        adr = self.model.jnt_qposadr[jid]
        self.data.qpos[adr:adr + 3] = pos
        self.data.qpos[adr + 3:adr + 7] = quat

    # --- control -------------------------------------------------------------------------------------
    def step(self, joint_targets: np.ndarray, gripper_open: float) -> None:
        """One 20 Hz control step; raises :class:`SimulationUnstable` on NaN or exploding velocities.

        Ends with a forward pass: ``mj_step`` leaves body, camera and contact quantities at the start of its last
        substep, one 2-ms substep behind the joint positions it integrated. Without it the images, the wrist
        camera's pose and the success checks would lag the recorded joints (and a calibration computing the
        wrist camera from those joints would disagree with the recorded images). The dynamics do not change.
        """
        self.gripper_command = self._control_step(self.data, joint_targets, gripper_open)
        self.check_stable()
        mujoco.mj_forward(self.model, self.data)

    def _control_step(self, data: mujoco.MjData, joint_targets: np.ndarray, gripper_open: float) -> float:
        data.ctrl[self.arm_ctrl] = np.clip(joint_targets[:NUM_JOINTS], robot.JOINT_LOWER, robot.JOINT_UPPER)
        command = 1.0 if gripper_open >= 0.5 else 0.0
        data.ctrl[self.grip_ctrl] = 255.0 * command
        mujoco.mj_step(self.model, data, nstep=SUBSTEPS)
        return command

    def rollout_joint_positions(self, actions: np.ndarray,
                                until: Callable[[Physics], bool] | None = None) -> np.ndarray:
        """Joint positions (len(actions)+1, 7): now and after each action executed open loop from the current
        state, simulated on a copy of the state (this one does not change; no rendering). What a demonstration
        of ``actions`` records as ``joint_positions``. Steps after the state turns non-finite repeat the last
        finite one. With ``until`` (called after each action with a view of the copied state; the oracle agent
        passes a task's success through :class:`genima.sim.expert.DemoEnd`) the rollout ends after the first
        action for which it returns True, as a demonstration collected with ``stop_at_success`` does."""
        data = copy.copy(self.data)
        view = copy.copy(self)
        view.data = data
        out = [data.qpos[self.arm_qpos].copy()]
        for action in actions:
            self._control_step(data, action[:NUM_JOINTS], float(action[NUM_JOINTS]))
            q = data.qpos[self.arm_qpos]
            out.append(q.copy() if np.all(np.isfinite(q)) else out[-1])
            if until is not None and until(view):
                break
        return np.stack(out)

    def check_stable(self) -> None:
        d = self.data
        if not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
            raise SimulationUnstable(f"NaN in the simulation state at t={d.time:.2f} s")
        W = mujoco.mjtWarning
        for warning, what in ((W.mjWARN_BADQPOS, "NaN or huge positions"), (W.mjWARN_BADQVEL, "NaN or huge velocities"),
                              (W.mjWARN_BADQACC, "bad accelerations (exploding contacts)")):
            if d.warning[warning].number > 0:  # MuJoCo reset the state itself; the episode is lost anyway
                raise SimulationUnstable(f"{what} at t={d.time:.2f} s")
        arm = float(np.max(np.abs(d.qvel[self.arm_qvel])))
        if arm > MAX_QVEL:
            raise SimulationUnstable(f"arm joint velocity {arm:.0f} exceeds {MAX_QVEL:.0f} at t={d.time:.2f} s")
        fast = float(np.max(np.abs(d.qvel)))
        if fast > MAX_QVEL_ANY:
            raise SimulationUnstable(f"velocity {fast:.0f} exceeds {MAX_QVEL_ANY:.0f} at t={d.time:.2f} s")
