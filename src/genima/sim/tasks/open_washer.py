"""open_washer: a front-loading washing machine; pull its round door open by the handle.

Success (RLBench's ``open_washing_machine`` condition): the door is open by at least 40 degrees.
"""

from __future__ import annotations

import numpy as np

from genima.sim.tasks import register
from genima.sim.tasks._door import DOOR_T, HingedDoorTask
from genima.sim.tasks.base import FIXED_OBJECT, VISUAL_ONLY, G, PoseRange

D, W, H = 0.32, 0.36, 0.40
RADIUS, DOOR_Z = 0.10, 0.17
WHITE = [0.94, 0.94, 0.95, 1]
GREY = [0.7, 0.72, 0.75, 1]


@register
class OpenWasher(HingedDoorTask):
    name = "open_washer"
    goals = ("open washing machine", "open the washing machine door", "pull the washing machine door open")
    pose_range = PoseRange(x=(0.64, 0.72), y=(-0.12, 0.12), yaw=(np.pi - 0.25, np.pi + 0.25))
    door_size = (2 * RADIUS, 2 * RADIUS)
    door_center = (0.0, DOOR_Z)
    round_door = True
    door_rgba = tuple(GREY)
    handle_inset = 0.025
    handle_half_length = 0.035
    handle_standoff = 0.035
    success_value = np.deg2rad(40)
    travel = np.deg2rad(55)
    move_duration = 2.5

    def decorate(self, root, door) -> None:
        box, cyl = G.mjGEOM_BOX, G.mjGEOM_CYLINDER
        front = self.door_quat()
        root.add_geom(name="open_washer_cabinet", type=box, size=[D / 2, W / 2, H / 2], pos=[-D / 2, 0, H / 2],
                      rgba=WHITE, **FIXED_OBJECT)
        # the drum opening behind the door, the control panel with a dial and a display, the soap drawer
        root.add_geom(name="open_washer_drum", type=cyl, size=[RADIUS - 0.015, 0.0015, 0], pos=[0.0015, 0, DOOR_Z],
                      quat=front, rgba=[0.15, 0.15, 0.17, 1], **VISUAL_ONLY)
        root.add_geom(name="open_washer_panel", type=box, size=[0.002, W / 2 - 0.01, 0.035],
                      pos=[0.002, 0, H - 0.045], rgba=[0.85, 0.86, 0.88, 1], **VISUAL_ONLY)
        root.add_geom(name="open_washer_dial", type=cyl, size=[0.022, 0.008, 0], pos=[0.008, -0.09, H - 0.045],
                      quat=front, rgba=GREY, **VISUAL_ONLY)
        root.add_geom(name="open_washer_display", type=box, size=[0.002, 0.04, 0.015], pos=[0.005, 0.03, H - 0.045],
                      rgba=[0.1, 0.25, 0.3, 1], **VISUAL_ONLY)
        root.add_geom(name="open_washer_soap_drawer", type=box, size=[0.004, 0.045, 0.018],
                      pos=[0.004, 0.12, H - 0.045], rgba=[0.9, 0.9, 0.92, 1], **VISUAL_ONLY)
        side = self.hinge_side
        door.add_geom(name="open_washer_glass", type=cyl, size=[0.7 * RADIUS, 0.0015, 0],
                      pos=[DOOR_T + 0.0015, -side * RADIUS, 0], quat=front, rgba=[0.25, 0.35, 0.45, 1], **VISUAL_ONLY)
