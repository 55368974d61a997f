"""Franka Panda constants shared by the scene, the kinematics, the IK and the environment."""

from __future__ import annotations

import numpy as np

ARM_JOINTS: tuple[str, ...] = tuple(f"joint{i}" for i in range(1, 8))
FINGER_JOINTS: tuple[str, ...] = ("finger_joint1", "finger_joint2")
ROBOT_BODIES: tuple[str, ...] = ("link0", *(f"link{i}" for i in range(1, 8)), "hand", "left_finger", "right_finger")

#: Start configuration: Franka's "ready" pose (hand above the table, pointing down), like RLBench's start.
HOME_QPOS = np.array([0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398])

#: Joint limits of the arm (menagerie panda.xml).
JOINT_LOWER = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
JOINT_UPPER = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])

#: Tool centre point: between the finger pads, along the hand's z axis (Franka's flange-to-TCP is 0.1034 m).
TCP_OFFSET = np.array([0.0, 0.0, 0.1034])

#: Fully open finger joint position (each finger), metres.
FINGER_OPEN = 0.04

#: Bodies whose frames are the rendered links (LINK_NAMES: joint2, joint4, joint6 frames and the TCP).
LINK_BODIES: tuple[str, ...] = ("link2", "link4", "link6", "hand")
