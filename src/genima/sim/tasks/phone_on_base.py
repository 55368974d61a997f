"""phone_on_base: a smartphone lies on the table; put it on its charging base.

Success: the phone rests on the base (centre within 3 cm of the base's centre, on top of it).
"""

from __future__ import annotations

import numpy as np

from genima.sim.tasks import register
from genima.sim.tasks._pick import PickTask
from genima.sim.tasks.base import FIXED_OBJECT, LOOSE_OBJECT, G, PoseRange

PHONE = (0.038, 0.07, 0.006)  # half sizes
BASE = (0.05, 0.085, 0.01)


@register
class PhoneOnBase(PickTask):
    name = "phone_on_base"
    goals = ("put the phone on the base", "put the phone on its charger", "place the phone on the charging base")
    pose_range = PoseRange(x=(0.55, 0.65), y=(-0.22, 0.22), yaw=(-0.4, 0.4))
    object_range = PoseRange(x=(0.40, 0.60), y=(-0.25, 0.25), yaw=(-0.4, 0.4))
    object_z = PHONE[2] + 0.001
    finger_local = (1.0, 0.0, 0.0)  # close across the phone's short side
    place_height = 2 * BASE[2] + PHONE[2] + 0.012
    min_separation = 0.2

    def build_objects(self, root, spec) -> None:
        root.add_geom(name="phone_on_base_base", type=G.mjGEOM_BOX, size=list(BASE), pos=[0, 0, BASE[2]],
                      rgba=[0.92, 0.92, 0.92, 1], **FIXED_OBJECT)
        root.add_geom(name="phone_on_base_pad", type=G.mjGEOM_BOX, size=[BASE[0] - 0.01, BASE[1] - 0.01, 0.001],
                      pos=[0, 0, 2 * BASE[2] + 0.001], rgba=[0.3, 0.6, 0.9, 1], contype=0, conaffinity=0)
        root.add_site(name="phone_on_base_place", pos=[0, 0, 2 * BASE[2]], size=[0.005, 0, 0], rgba=[0, 0, 0, 0],
                      group=4)
        phone = spec.worldbody.add_body(name=self.object)
        phone.add_freejoint(name=f"{self.object}_free")
        phone.add_geom(name="phone_on_base_phone", type=G.mjGEOM_BOX, size=list(PHONE), rgba=[0.08, 0.08, 0.1, 1],
                       mass=0.05, friction=[1.5, 0.01, 0.001], **LOOSE_OBJECT)
        phone.add_geom(name="phone_on_base_screen", type=G.mjGEOM_BOX,
                       size=[PHONE[0] - 0.004, PHONE[1] - 0.008, 0.0005],
                       pos=[0, 0, PHONE[2]], rgba=[0.15, 0.3, 0.45, 1], contype=0, conaffinity=0, mass=0.001)
        phone.add_site(name="phone_on_base_grasp", pos=[0, 0, 0], size=[0.005, 0, 0], rgba=[0, 0, 0, 0], group=4)

    def success(self, physics) -> bool:
        phone, _ = physics.body_pose(self.object)
        pos, R = physics.body_pose(self.root)
        local = R.T @ (phone - pos)
        return bool(np.linalg.norm(local[:2]) < 0.03 and 2 * BASE[2] < local[2] < 2 * BASE[2] + 0.02)
