"""open_microwave: a microwave oven facing the robot; pull its door open by the handle bar.

Success: the door is open by at least 55 degrees.
"""

from __future__ import annotations

import mujoco
import numpy as np

from genima.sim.tasks import register
from genima.sim.tasks._articulated import HandleTask
from genima.sim.tasks._furniture import handle_bar, hollow_box
from genima.sim.tasks.base import FIXED_OBJECT, G, PoseRange

D, W, H = 0.26, 0.40, 0.24
DOOR_W = 0.29


@register
class OpenMicrowave(HandleTask):
    name = "open_microwave"
    goals = ("open the microwave", "open the microwave door", "pull the microwave door open")
    pose_range = PoseRange(x=(0.66, 0.74), y=(-0.12, 0.12), yaw=(np.pi - 0.3, np.pi + 0.3))
    joint = "open_microwave_door_hinge"
    success_value = np.deg2rad(55)
    travel = np.deg2rad(72)
    approach_local = (-1.0, 0.0, 0.0)
    finger_local = (0.0, 1.0, 0.0)
    pitch_down = 45.0
    move_duration = 3.0
    turn_hand = 0.5

    def build_objects(self, root, spec) -> None:
        body = root.add_body(name="open_microwave_body", pos=[-D / 2, 0, 0])
        hollow_box(body, "open_microwave", (D, W, H), [0.2, 0.2, 0.22, 1], open_side="+x")
        panel_w = W - DOOR_W - 0.01
        root.add_geom(name="open_microwave_panel", type=G.mjGEOM_BOX, size=[0.006, panel_w / 2, H / 2 - 0.005],
                      pos=[-0.006, -W / 2 + panel_w / 2, H / 2], rgba=[0.12, 0.12, 0.13, 1], **FIXED_OBJECT)
        for k, z in enumerate((0.16, 0.11, 0.06)):
            root.add_geom(name=f"open_microwave_knob{k}", type=G.mjGEOM_CYLINDER, size=[0.012, 0.006, 0],
                          pos=[0.004, -W / 2 + panel_w / 2, z], quat=[0.7071068, 0, 0.7071068, 0],
                          rgba=[0.7, 0.7, 0.7, 1], contype=0, conaffinity=0)
        door = root.add_body(name="open_microwave_door", pos=[0.01, W / 2, 0])
        door.add_joint(name=self.joint, type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1], range=[0, 2.0],
                       damping=0.3, frictionloss=0.2, armature=0.01)
        door.add_geom(name="open_microwave_door", type=G.mjGEOM_BOX, size=[0.008, DOOR_W / 2, H / 2 - 0.005],
                      pos=[0, -DOOR_W / 2, H / 2], rgba=[0.25, 0.25, 0.28, 1], mass=0.3, **FIXED_OBJECT)
        door.add_geom(name="open_microwave_glass", type=G.mjGEOM_BOX, size=[0.002, DOOR_W / 2 - 0.05, H / 2 - 0.05],
                      pos=[0.008, -DOOR_W / 2 + 0.01, H / 2], rgba=[0.1, 0.15, 0.2, 1], contype=0, conaffinity=0)
        handle_bar(door, "open_microwave", center=[0.008, -DOOR_W + 0.03, H / 2], along="z", half_length=0.07,
                   standoff=0.04)
