"""press_switch: a rocker switch on a wall box; press its raised side down to flip it.

Success: the rocker has flipped past 0.1 rad to the other side.
"""

from __future__ import annotations

import mujoco

from genima.sim.tasks import register
from genima.sim.tasks._press import PressTask
from genima.sim.tasks.base import FIXED_OBJECT, G, PoseRange

START_ANGLE = -0.25


@register
class PressSwitch(PressTask):
    name = "press_switch"
    goals = ("press the switch", "flip the switch", "press down the raised side of the switch")
    pose_range = PoseRange(x=(0.42, 0.62), y=(-0.25, 0.25), yaw=(-0.6, 0.6))
    joint = "press_switch_rocker"
    success_value = 0.1
    press_depth = 0.008

    def build_objects(self, root, spec) -> None:
        root.add_geom(name="press_switch_box", type=G.mjGEOM_BOX, size=[0.06, 0.045, 0.03], pos=[0, 0, 0.03],
                      rgba=[0.92, 0.92, 0.88, 1], **FIXED_OBJECT)
        rocker = root.add_body(name="press_switch_rocker_body", pos=[0, 0, 0.066])
        rocker.add_joint(name=self.joint, type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 1, 0], range=[-0.3, 0.3],
                         damping=0.2, frictionloss=0.05, armature=0.001)
        rocker.add_geom(name="press_switch_lever", type=G.mjGEOM_BOX, size=[0.04, 0.025, 0.006], pos=[0, 0, 0],
                        rgba=[0.25, 0.25, 0.28, 1], mass=0.01, **FIXED_OBJECT)
        rocker.add_geom(name="press_switch_mark", type=G.mjGEOM_BOX, size=[0.008, 0.02, 0.0015],
                        pos=[0.028, 0, 0.006], rgba=[0.9, 0.2, 0.1, 1], mass=0.001, contype=0, conaffinity=0)
        rocker.add_site(name="press_switch_press", pos=[0.03, 0, 0.006], size=[0.005, 0, 0], rgba=[0, 0, 0, 0],
                        group=4)

    def randomize(self, physics, rng) -> None:
        super().randomize(physics, rng)
        physics.set_joint_qpos(self.joint, START_ANGLE)
