"""toilet_seat_up: a toilet with its seat down; lift the seat by the tab at its front edge.

Success: the seat is up by at least 50 degrees.
"""

from __future__ import annotations

from genima.sim.tasks import register
from genima.sim.tasks._lid import HingedLidTask
from genima.sim.tasks.base import FIXED_OBJECT, VISUAL_ONLY, G, PoseRange

WHITE = (0.93, 0.93, 0.95, 1)


@register
class ToiletSeatUp(HingedLidTask):
    name = "toilet_seat_up"
    goals = ("lift toilet seat up", "put the toilet seat up", "raise the toilet seat")
    # the tank stands at the back, away from the robot (yaw ~ 0: the seat's front faces +x)
    pose_range = PoseRange(x=(0.50, 0.58), y=(-0.15, 0.15), yaw=(-0.3, 0.3))
    size = (0.24, 0.2, 0.13)
    lid_rgba = WHITE
    tab_rgba = (0.8, 0.8, 0.85, 1)
    walls = False
    lid_thickness = 0.008

    def decorate(self, root, lid) -> None:
        L, W, H = self.size
        root.add_geom(name="toilet_seat_up_bowl", type=G.mjGEOM_CYLINDER, size=[W / 2, H / 2, 0], pos=[0, 0, H / 2],
                      rgba=list(WHITE), **FIXED_OBJECT)
        root.add_geom(name="toilet_seat_up_bowl_front", type=G.mjGEOM_CYLINDER, size=[W / 2 - 0.01, H / 2 - 0.01, 0],
                      pos=[L / 2 - W / 2 + 0.01, 0, H / 2 - 0.01], rgba=list(WHITE), **FIXED_OBJECT)
        root.add_geom(name="toilet_seat_up_water", type=G.mjGEOM_CYLINDER, size=[W / 2 - 0.03, 0.001, 0],
                      pos=[0.01, 0, H + 0.0005], rgba=[0.55, 0.7, 0.85, 1], **VISUAL_ONLY)
        root.add_geom(name="toilet_seat_up_tank", type=G.mjGEOM_BOX, size=[0.05, W / 2 + 0.02, 0.11],
                      pos=[-L / 2 - 0.055, 0, 0.11 + H / 3], rgba=list(WHITE), **FIXED_OBJECT)
        root.add_geom(name="toilet_seat_up_flush", type=G.mjGEOM_CYLINDER, size=[0.012, 0.004, 0],
                      pos=[-L / 2 - 0.055, 0.05, 0.22 + H / 3 + 0.004], rgba=[0.7, 0.7, 0.72, 1], **VISUAL_ONLY)
        lid.add_geom(name="toilet_seat_up_ring", type=G.mjGEOM_CYLINDER, size=[W / 2 - 0.005, 0.004, 0],
                     pos=[L / 2 + 0.01, 0, 2 * self.lid_thickness + 0.004], quat=[1, 0, 0, 0],
                     rgba=[0.97, 0.97, 0.98, 1], mass=0.02, **VISUAL_ONLY)
