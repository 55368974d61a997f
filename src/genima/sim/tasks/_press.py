"""Shared expert for pressing tasks: a closed gripper comes down on a site and presses a joint in.

Used by push_button, turn_on_lamp and press_switch (one code path, parameterised per task).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from genima.sim.expert import Waypoint
from genima.sim.geometry import rot_z
from genima.sim.tasks.base import TOP_DOWN, Task, grasp_rotation


class PressTask(Task):
    """Press ``<root>_press`` site top-down by ``press_depth``; success when ``joint`` passes ``success_value``."""

    joint: ClassVar[str]
    success_value: ClassVar[float]  # signed joint position that counts as pressed
    press_depth: ClassVar[float] = 0.012
    hover: ClassVar[float] = 0.08
    #: Direction (root frame) of the gripper's long side; keep it clear of the object's tall parts.
    finger_local: ClassVar[tuple[float, float, float]] = (1.0, 0.0, 0.0)

    def randomize(self, physics, rng) -> None:
        super().randomize(physics, rng)
        self.pressed = False

    def success(self, physics) -> bool:
        return physics.joint_qpos(self.joint) * np.sign(self.success_value) >= abs(self.success_value)

    def reference_grasp(self, physics) -> np.ndarray:
        """The grasp for the object at the middle of its yaw range, of the two half-turns the one nearer the
        current TCP: the reference that picks each episode's half-turn.

        Picking the half-turn nearer the *current* TCP instead flips the wrist roll by pi between episodes whose
        object yaw falls either side of the point where both are equally near (it lay inside the yaw range:
        push_button's demos ended at a wrist roll of -0.6 or +2.5 rad). The controller cannot tell those
        apart from a few pixels of sphere stripes, so it averaged them. Against the middle-of-range grasp
        every yaw in the range (+-0.6 rad about it) picks the same half-turn.
        """
        middle = rot_z(float(np.mean(self.pose_range.yaw))) @ np.asarray(self.finger_local)
        return grasp_rotation(TOP_DOWN, middle, reference=physics.tcp_pose()[1])

    def waypoints(self, physics) -> list[Waypoint]:
        site = physics.site_pos(f"{self.root}_press")
        _, R_root = physics.body_pose(self.root)
        R = grasp_rotation(TOP_DOWN, R_root @ np.asarray(self.finger_local), reference=self.reference_grasp(physics))
        up = np.array([0.0, 0.0, 1.0])
        return [
            Waypoint(None, None, 0.0, 0.4),
            Waypoint(site + self.hover * up, R, 0.0, 2.0),
            Waypoint(site - self.press_depth * up, R, 0.0, 1.2, linear=True),
            Waypoint(None, None, 0.0, 0.3),
            Waypoint(site + self.hover * up, R, 0.0, 1.0, linear=True),
        ]
