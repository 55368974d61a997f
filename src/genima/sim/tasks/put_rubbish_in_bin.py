"""put_rubbish_in_bin: a crumpled paper ball lies on the table next to a waste bin; drop it in.

Success: the ball is inside the bin (within its walls, below its rim).
"""

from __future__ import annotations

import numpy as np

from genima.sim.tasks import register
from genima.sim.tasks._furniture import hollow_box
from genima.sim.tasks._pick import PickTask
from genima.sim.tasks.base import LOOSE_OBJECT, G, PoseRange

BIN, BIN_H, BALL_R = 0.17, 0.12, 0.027


@register
class PutRubbishInBin(PickTask):
    name = "put_rubbish_in_bin"
    goals = ("put rubbish in bin", "throw the paper ball in the bin", "drop the rubbish into the bin")
    pose_range = PoseRange(x=(0.55, 0.65), y=(-0.2, 0.2), yaw=(-0.5, 0.5))
    object_range = PoseRange(x=(0.40, 0.62), y=(-0.25, 0.25))
    object_z = BALL_R + 0.001
    place_height = BIN_H + 0.025
    min_separation = 0.17

    def build_objects(self, root, spec) -> None:
        hollow_box(root, "put_rubbish_in_bin", (BIN, BIN, BIN_H), [0.2, 0.3, 0.55, 1], open_side="+z",
                   thickness=0.008)
        root.add_site(name="put_rubbish_in_bin_place", pos=[0, 0, 0], size=[0.005, 0, 0], rgba=[0, 0, 0, 0],
                      group=4)
        ball = spec.worldbody.add_body(name=self.object)
        ball.add_freejoint(name=f"{self.object}_free")
        ball.add_geom(name="put_rubbish_in_bin_paper", type=G.mjGEOM_ELLIPSOID,
                      size=[BALL_R, BALL_R * 0.9, BALL_R * 0.85],
                      rgba=[0.9, 0.9, 0.86, 1], mass=0.01, friction=[2.0, 0.02, 0.002], **LOOSE_OBJECT)
        ball.add_site(name="put_rubbish_in_bin_grasp", pos=[0, 0, 0], size=[0.005, 0, 0], rgba=[0, 0, 0, 0],
                      group=4)

    def success(self, physics) -> bool:
        ball, _ = physics.body_pose(self.object)
        pos, R = physics.body_pose(self.root)
        local = R.T @ (ball - pos)
        return bool(np.all(np.abs(local[:2]) < BIN / 2 - 0.008) and local[2] < BIN_H)
