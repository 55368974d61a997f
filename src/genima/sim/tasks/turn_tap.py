"""turn_tap: a kitchen tap with a lever handle on top; grasp the lever and turn it a quarter turn.

Success: the lever is turned by at least 60 degrees.
"""

from __future__ import annotations

import mujoco
import numpy as np

from genima.sim.tasks import register
from genima.sim.tasks._articulated import HandleTask
from genima.sim.tasks.base import FIXED_OBJECT, VISUAL_ONLY, G, PoseRange

CHROME = [0.75, 0.77, 0.8, 1]


@register
class TurnTap(HandleTask):
    name = "turn_tap"
    goals = ("turn the tap", "turn the tap handle", "rotate the tap's lever")
    pose_range = PoseRange(x=(0.48, 0.62), y=(-0.2, 0.2), yaw=(-0.5, 0.5))
    joint = "turn_tap_lever_hinge"
    success_value = np.deg2rad(60)
    travel = np.deg2rad(90)
    approach_local = (0.0, 0.0, -1.0)  # top-down onto the lever
    finger_local = (0.0, 1.0, 0.0)  # fingers close across the lever
    turn_hand = 1.0  # a rotation about the vertical is just the wrist turning
    pre_distance = 0.08
    move_duration = 2.5

    def build_objects(self, root, spec) -> None:
        root.add_geom(name="turn_tap_plate", type=G.mjGEOM_CYLINDER, size=[0.05, 0.005, 0], pos=[0, 0, 0.005],
                      rgba=CHROME, **FIXED_OBJECT)
        root.add_geom(name="turn_tap_pillar", type=G.mjGEOM_CYLINDER, size=[0.018, 0.06, 0], pos=[0, 0, 0.065],
                      rgba=CHROME, **FIXED_OBJECT)
        root.add_geom(name="turn_tap_spout", type=G.mjGEOM_CAPSULE, size=[0.011, 0.06, 0], pos=[-0.06, 0, 0.11],
                      quat=[0.7071068, 0, 0.7071068, 0], rgba=CHROME, **VISUAL_ONLY)
        root.add_geom(name="turn_tap_mouth", type=G.mjGEOM_CYLINDER, size=[0.012, 0.012, 0], pos=[-0.115, 0, 0.098],
                      rgba=CHROME, **VISUAL_ONLY)
        lever = root.add_body(name="turn_tap_lever", pos=[0, 0, 0.13])
        lever.add_joint(name=self.joint, type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1], range=[-0.2, 2.0],
                        damping=0.1, frictionloss=0.05, armature=0.005)
        lever.add_geom(name="turn_tap_hub", type=G.mjGEOM_CYLINDER, size=[0.02, 0.012, 0], pos=[0, 0, 0.0],
                       rgba=CHROME, mass=0.02, **FIXED_OBJECT)
        lever.add_geom(name="turn_tap_lever", type=G.mjGEOM_CAPSULE, size=[0.008, 0.045, 0], pos=[0.055, 0, 0.006],
                       quat=[0.7071068, 0, 0.7071068, 0], rgba=[0.85, 0.2, 0.15, 1], mass=0.01,
                       friction=[1.5, 0.005, 0.0001], **FIXED_OBJECT)
        lever.add_site(name="turn_tap_handle", pos=[0.07, 0, 0.006], size=[0.005, 0, 0], rgba=[0, 0, 0, 0], group=4)
