"""Shared expert for pressing tasks: a closed gripper comes down on a site and presses a joint in.

Used by push_button, turn_on_lamp and press_switch (one code path, parameterised per task).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from genima.sim.expert import Waypoint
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

    def waypoints(self, physics) -> list[Waypoint]:
        site = physics.site_pos(f"{self.root}_press")
        _, R_root = physics.body_pose(self.root)
        R = grasp_rotation(TOP_DOWN, R_root @ np.asarray(self.finger_local), reference=physics.tcp_pose()[1])
        up = np.array([0.0, 0.0, 1.0])
        return [
            Waypoint(None, None, 0.0, 0.4),
            Waypoint(site + self.hover * up, R, 0.0, 2.0),
            Waypoint(site - self.press_depth * up, R, 0.0, 1.2, linear=True),
            Waypoint(None, None, 0.0, 0.3),
            Waypoint(site + self.hover * up, R, 0.0, 1.0, linear=True),
        ]
