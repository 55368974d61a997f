"""open_door: a door standing in its frame on the table; pull it open by its handle bar.

Success (RLBench's ``open_door`` condition): the door is open by at least 25 degrees.
"""

from __future__ import annotations

import numpy as np

from genima.sim.tasks import register
from genima.sim.tasks._door import DOOR_T, HingedDoorTask
from genima.sim.tasks.base import FIXED_OBJECT, VISUAL_ONLY, G, PoseRange

DOOR_W, DOOR_H, FOOT = 0.30, 0.46, 0.03
FRAME_RGBA = [0.93, 0.92, 0.88, 1]
INSET_RGBA = [0.5, 0.3, 0.16, 1]


@register
class OpenDoor(HingedDoorTask):
    name = "open_door"
    goals = ("open the door", "grip the handle and pull the door open", "pull the door open")
    pose_range = PoseRange(x=(0.70, 0.78), y=(-0.12, 0.12), yaw=(np.pi - 0.25, np.pi + 0.25))
    door_size = (DOOR_W, DOOR_H)
    door_center = (0.0, FOOT + DOOR_H / 2 + 0.003)
    door_rgba = (0.6, 0.38, 0.2, 1)
    handle_half_length = 0.05
    success_value = np.deg2rad(25)
    travel = np.deg2rad(40)
    move_duration = 2.5

    def decorate(self, root, door) -> None:
        box = G.mjGEOM_BOX
        post_y = DOOR_W / 2 + 0.02
        top = FOOT + DOOR_H + 0.01
        for name, size, pos in (
            ("foot", [0.08, post_y + 0.02, FOOT / 2], [-0.04, 0, FOOT / 2]),
            ("post_l", [0.02, 0.02, top / 2], [-0.02, post_y, top / 2]),
            ("post_r", [0.02, 0.02, top / 2], [-0.02, -post_y, top / 2]),
            ("lintel", [0.02, post_y + 0.02, 0.02], [-0.02, 0, top + 0.02]),
        ):
            root.add_geom(name=f"open_door_frame_{name}", type=box, size=size, pos=pos, rgba=FRAME_RGBA,
                          **FIXED_OBJECT)
        # two recessed-looking panels on the door's face, and a keyhole plate below the handle
        side = self.hinge_side
        for k, dz in enumerate((DOOR_H / 4, -DOOR_H / 4)):
            door.add_geom(name=f"open_door_inset{k}", type=box, size=[0.001, DOOR_W / 2 - 0.05, DOOR_H / 4 - 0.04],
                          pos=[DOOR_T + 0.001, -side * DOOR_W / 2, dz], rgba=INSET_RGBA, **VISUAL_ONLY)
        door.add_geom(name="open_door_keyhole", type=G.mjGEOM_CYLINDER, size=[0.008, 0.002, 0],
                      pos=[DOOR_T + 0.002, -side * (DOOR_W - self.handle_inset), -0.08], quat=self.door_quat(),
                      rgba=[0.2, 0.2, 0.2, 1], **VISUAL_ONLY)
