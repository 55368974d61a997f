"""take_lid_off_saucepan: a steel saucepan with its lid on; lift the lid off by its knob.

Success: the lid is at least 6 cm above the pan's rim or 12 cm to the side of the pan.
"""

from __future__ import annotations

import numpy as np

from genima.sim.tasks import register
from genima.sim.tasks._pick import PickTask
from genima.sim.tasks.base import FIXED_OBJECT, LOOSE_OBJECT, G, PoseRange

PAN_R, PAN_HALF_H = 0.08, 0.04
LID_HALF_T = 0.004
STEEL = [0.7, 0.72, 0.75, 1]


@register
class TakeLidOffSaucepan(PickTask):
    name = "take_lid_off_saucepan"
    goals = ("take the lid off the saucepan", "remove the lid from the pan", "lift the lid off the saucepan")
    pose_range = PoseRange(x=(0.45, 0.62), y=(-0.2, 0.2), yaw=(-np.pi, np.pi))
    object_z = 2 * PAN_HALF_H + LID_HALF_T + 0.001
    carry = (0.0, 0.0)
    lift = 0.16

    def build_objects(self, root, spec) -> None:
        root.add_geom(name="take_lid_off_saucepan_pan", type=G.mjGEOM_CYLINDER, size=[PAN_R, PAN_HALF_H, 0],
                      pos=[0, 0, PAN_HALF_H], rgba=STEEL, **FIXED_OBJECT)
        root.add_geom(name="take_lid_off_saucepan_handle", type=G.mjGEOM_BOX, size=[0.07, 0.012, 0.008],
                      pos=[PAN_R + 0.065, 0, 2 * PAN_HALF_H - 0.012], rgba=[0.1, 0.1, 0.1, 1], **FIXED_OBJECT)
        lid = spec.worldbody.add_body(name=self.object)  # free bodies must be top level
        lid.add_freejoint(name=f"{self.object}_free")
        lid.add_geom(name="take_lid_off_saucepan_lid", type=G.mjGEOM_CYLINDER, size=[PAN_R + 0.006, LID_HALF_T, 0],
                     rgba=[0.55, 0.57, 0.6, 1], mass=0.08, **LOOSE_OBJECT)
        lid.add_geom(name="take_lid_off_saucepan_knob", type=G.mjGEOM_CYLINDER, size=[0.013, 0.014, 0],
                     pos=[0, 0, LID_HALF_T + 0.014], rgba=[0.08, 0.08, 0.08, 1], mass=0.01,
                     friction=[1.5, 0.01, 0.001], **LOOSE_OBJECT)
        lid.add_site(name="take_lid_off_saucepan_grasp", pos=[0, 0, LID_HALF_T + 0.016], size=[0.005, 0, 0],
                     rgba=[0, 0, 0, 0], group=4)

    def success(self, physics) -> bool:
        lid, _ = physics.body_pose(self.object)
        pan = physics.model.body_pos[physics.model.body(self.root).id]
        return bool(lid[2] >= self.object_z + 0.06 or np.linalg.norm(lid[:2] - pan[:2]) >= PAN_R + 0.04)
