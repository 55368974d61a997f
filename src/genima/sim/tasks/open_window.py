"""open_window: a sliding window in its frame; grasp the sash handle and slide the window open.

Success: the sash has slid open by at least 10 cm.
"""

from __future__ import annotations

import mujoco
import numpy as np

from genima.sim.tasks import register
from genima.sim.tasks._articulated import HandleTask
from genima.sim.tasks._furniture import handle_bar
from genima.sim.tasks.base import FIXED_OBJECT, G, PoseRange

W, H, T = 0.50, 0.42, 0.03  # frame width, height, depth
FRAME = [0.92, 0.92, 0.9, 1]


@register
class OpenWindow(HandleTask):
    name = "open_window"
    goals = ("open the window", "slide the window open", "slide the window sash to the side")
    pose_range = PoseRange(x=(0.66, 0.74), y=(-0.1, 0.1), yaw=(np.pi - 0.3, np.pi + 0.3))
    joint = "open_window_slide"
    success_value = 0.10
    motion = "slide"
    travel = 0.15
    approach_local = (-1.0, 0.0, 0.0)
    finger_local = (0.0, 1.0, 0.0)
    pitch_down = 35.0
    move_duration = 2.0

    def build_objects(self, root, spec) -> None:
        box = G.mjGEOM_BOX
        for name, size, pos in (
            ("bottom", [T, W / 2, 0.02], [0, 0, 0.02]), ("top", [T, W / 2, 0.015], [0, 0, H - 0.015]),
            ("left", [T, 0.015, H / 2], [0, W / 2 - 0.015, H / 2]),
            ("right", [T, 0.015, H / 2], [0, -W / 2 + 0.015, H / 2]),
        ):
            root.add_geom(name=f"open_window_frame_{name}", type=box, size=size, pos=pos, rgba=FRAME, **FIXED_OBJECT)
        root.add_geom(name="open_window_fixed_pane", type=box, size=[0.003, W / 4 - 0.015, H / 2 - 0.035],
                      pos=[-0.015, W / 4 - 0.0075, H / 2 + 0.0025], rgba=[0.6, 0.8, 0.95, 0.5], contype=0,
                      conaffinity=0)
        sash = root.add_body(name="open_window_sash", pos=[0.012, -W / 4 + 0.0075, H / 2 + 0.0025])
        sash.add_joint(name=self.joint, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 1, 0], range=[0, W / 2 - 0.03],
                       damping=5, frictionloss=0.5, armature=0.05)
        half_w, half_h = W / 4 - 0.015, H / 2 - 0.035
        sash.add_geom(name="open_window_glass", type=box, size=[0.003, half_w - 0.02, half_h - 0.02],
                      rgba=[0.55, 0.75, 0.92, 0.55], mass=0.1, contype=0, conaffinity=0)
        for name, size, pos in (("l", [0.008, 0.012, half_h], [0, half_w - 0.012, 0]),
                                ("r", [0.008, 0.012, half_h], [0, -half_w + 0.012, 0]),
                                ("t", [0.008, half_w, 0.012], [0, 0, half_h - 0.012]),
                                ("b", [0.008, half_w, 0.012], [0, 0, -half_h + 0.012])):
            sash.add_geom(name=f"open_window_sash_{name}", type=box, size=size, pos=pos, rgba=[0.85, 0.85, 0.82, 1],
                          mass=0.05, **FIXED_OBJECT)
        handle_bar(sash, "open_window", center=[0.008, -half_w + 0.012, 0.03], along="z", half_length=0.05,
                   standoff=0.035)
