"""open_microwave: a microwave oven on a low stand, facing the robot; pull its door open by the handle bar.

Success: the door is open by at least 60 degrees (far enough to put something in); the expert swings it
85 degrees on the arc (the door lags the hand by ~10 degrees as the bar rolls in the fingers).
"""

from __future__ import annotations

import numpy as np

from genima.sim.tasks import register
from genima.sim.tasks._door import DOOR_T, HingedDoorTask
from genima.sim.tasks._furniture import hollow_box
from genima.sim.tasks.base import FIXED_OBJECT, VISUAL_ONLY, G, PoseRange

D, W, H = 0.26, 0.40, 0.24
STAND = 0.12  # the oven stands on a small cabinet
DOOR_W = 0.28


@register
class OpenMicrowave(HingedDoorTask):
    name = "open_microwave"
    goals = ("open microwave", "open the microwave door", "pull the microwave door open")
    pose_range = PoseRange(x=(0.72, 0.80), y=(-0.12, 0.12), yaw=(np.pi - 0.25, np.pi + 0.25))
    door_size = (DOOR_W, H - 0.01)
    door_center = (W / 2 - DOOR_W / 2 - 0.005, STAND + H / 2)
    hinge_side = 1
    door_rgba = (0.25, 0.25, 0.28, 1)
    handle_half_length = 0.07
    grasp_offset = 0.5  # grasp the long bar above its middle, so its upper end stays clear of the palm
    success_value = np.deg2rad(60)
    travel = np.deg2rad(85)

    def decorate(self, root, door) -> None:
        root.add_geom(name="open_microwave_stand", type=G.mjGEOM_BOX, size=[D / 2, W / 2, STAND / 2],
                      pos=[-D / 2, 0, STAND / 2], rgba=[0.6, 0.45, 0.3, 1], **FIXED_OBJECT)
        oven = root.add_body(name="open_microwave_oven", pos=[-D / 2, 0, STAND])
        hollow_box(oven, "open_microwave", (D, W, H), [0.2, 0.2, 0.22, 1], open_side="+x")
        oven.add_geom(name="open_microwave_plate", type=G.mjGEOM_CYLINDER, size=[0.09, 0.004, 0],
                      pos=[0, W / 2 - DOOR_W / 2, 0.016], rgba=[0.85, 0.87, 0.9, 0.8], **VISUAL_ONLY)
        panel_w = W - DOOR_W - 0.01
        panel_y = -W / 2 + panel_w / 2
        root.add_geom(name="open_microwave_panel", type=G.mjGEOM_BOX, size=[0.006, panel_w / 2, H / 2 - 0.005],
                      pos=[-0.006, panel_y, STAND + H / 2], rgba=[0.12, 0.12, 0.13, 1], **FIXED_OBJECT)
        root.add_geom(name="open_microwave_display", type=G.mjGEOM_BOX, size=[0.002, panel_w / 2 - 0.012, 0.015],
                      pos=[0.001, panel_y, STAND + H - 0.04], rgba=[0.2, 0.6, 0.3, 1], **VISUAL_ONLY)
        for k, z in enumerate((0.14, 0.09)):
            root.add_geom(name=f"open_microwave_knob{k}", type=G.mjGEOM_CYLINDER, size=[0.014, 0.006, 0],
                          pos=[0.004, panel_y, STAND + z], quat=self.door_quat(), rgba=[0.7, 0.7, 0.7, 1],
                          **VISUAL_ONLY)
        side = self.hinge_side
        door.add_geom(name="open_microwave_window", type=G.mjGEOM_BOX, size=[0.002, DOOR_W / 2 - 0.05, H / 2 - 0.05],
                      pos=[DOOR_T + 0.001, -side * (DOOR_W / 2 + 0.01), 0], rgba=[0.1, 0.15, 0.2, 1], **VISUAL_ONLY)
