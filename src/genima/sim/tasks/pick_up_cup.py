"""pick_up_cup: a mug with a handle stands on the table; grasp it and lift it up.

Success: the cup is at least 10 cm above the table.
"""

from __future__ import annotations

import numpy as np

from genima.sim.tasks import register
from genima.sim.tasks._pick import PickTask
from genima.sim.tasks.base import LOOSE_OBJECT, G, PoseRange

RADIUS, HALF_H = 0.03, 0.045


@register
class PickUpCup(PickTask):
    name = "pick_up_cup"
    goals = ("pick up the red cup", "lift the red cup", "grasp the red cup and lift it")
    pose_range = PoseRange(x=(0.0, 0.0), y=(0.0, 0.0))  # the root is only a frame; the cup moves
    object_range = PoseRange(x=(0.42, 0.62), y=(-0.22, 0.22), yaw=(-np.pi, np.pi))
    object_z = HALF_H + 0.001
    finger_local = (1.0, 0.0, 0.0)  # the handle points along +y: close the fingers across x

    def build_objects(self, root, spec) -> None:
        cup = spec.worldbody.add_body(name=self.object)  # free bodies must be top level
        cup.add_freejoint(name=f"{self.object}_free")
        red = [0.8, 0.15, 0.12, 1]
        cup.add_geom(name="pick_up_cup_body", type=G.mjGEOM_CYLINDER, size=[RADIUS, HALF_H, 0], rgba=red,
                     mass=0.08, friction=[1.5, 0.01, 0.001], **LOOSE_OBJECT)
        cup.add_geom(name="pick_up_cup_inside", type=G.mjGEOM_CYLINDER, size=[RADIUS - 0.005, 0.001, 0],
                     pos=[0, 0, HALF_H], rgba=[0.3, 0.05, 0.05, 1], contype=0, conaffinity=0, mass=0.001)
        cup.add_geom(name="pick_up_cup_handle", type=G.mjGEOM_BOX, size=[0.006, 0.012, 0.025],
                     pos=[0, RADIUS + 0.01, 0.0], rgba=red, mass=0.005, **LOOSE_OBJECT)
        cup.add_site(name="pick_up_cup_grasp", pos=[0, 0, HALF_H - 0.025], size=[0.005, 0, 0], rgba=[0, 0, 0, 0],
                     group=4)

    def success(self, physics) -> bool:
        return self.object_height(physics) >= HALF_H + 0.10
