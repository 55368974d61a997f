"""put_knife_on_board: a kitchen knife lies on the table; put it on the wooden chopping board.

Success: the whole knife rests on the board.
"""

from __future__ import annotations

import numpy as np

from genima.sim.tasks import register
from genima.sim.tasks._pick import PickTask
from genima.sim.tasks.base import FIXED_OBJECT, LOOSE_OBJECT, G, PoseRange

BOARD = (0.14, 0.14, 0.01)  # half sizes
HANDLE = (0.045, 0.011, 0.011)
BLADE = (0.06, 0.018, 0.002)


@register
class PutKnifeOnBoard(PickTask):
    name = "put_knife_on_board"
    goals = ("put the knife on the chopping board", "place the knife on the board", "put the knife on the board")
    pose_range = PoseRange(x=(0.58, 0.66), y=(-0.2, 0.2), yaw=(-0.4, 0.4))
    object_range = PoseRange(x=(0.40, 0.60), y=(-0.25, 0.25), yaw=(-0.6, 0.6))
    object_z = HANDLE[2] + 0.001
    finger_local = (0.0, 1.0, 0.0)  # close across the handle
    place_height = 2 * BOARD[2] + HANDLE[2] + 0.015
    min_separation = 0.26
    place_offset = ((HANDLE[0] + 2 * BLADE[0] - HANDLE[0]) / 2, 0.0)  # centre the whole knife on the board

    def build_objects(self, root, spec) -> None:
        root.add_geom(name="put_knife_on_board_board", type=G.mjGEOM_BOX, size=list(BOARD), pos=[0, 0, BOARD[2]],
                      rgba=[0.7, 0.5, 0.3, 1], **FIXED_OBJECT)
        root.add_site(name="put_knife_on_board_place", pos=[0, 0, 2 * BOARD[2]], size=[0.005, 0, 0],
                      rgba=[0, 0, 0, 0], group=4)
        knife = spec.worldbody.add_body(name=self.object)
        knife.add_freejoint(name=f"{self.object}_free")
        knife.add_geom(name="put_knife_on_board_handle", type=G.mjGEOM_BOX, size=list(HANDLE),
                       rgba=[0.12, 0.1, 0.1, 1], mass=0.05, friction=[1.5, 0.01, 0.001], **LOOSE_OBJECT)
        knife.add_geom(name="put_knife_on_board_blade", type=G.mjGEOM_BOX, size=list(BLADE),
                       pos=[HANDLE[0] + BLADE[0], 0, -HANDLE[2] + BLADE[2]], rgba=[0.82, 0.84, 0.88, 1], mass=0.02,
                       **LOOSE_OBJECT)
        knife.add_site(name="put_knife_on_board_grasp", pos=[0, 0, 0], size=[0.005, 0, 0], rgba=[0, 0, 0, 0],
                       group=4)

    def success(self, physics) -> bool:
        m, d = physics.model, physics.data
        pos, R = physics.body_pose(self.root)
        for geom in ("put_knife_on_board_handle", "put_knife_on_board_blade"):
            local = R.T @ (d.geom_xpos[m.geom(geom).id] - pos)
            if not (np.all(np.abs(local[:2]) < np.array(BOARD[:2])) and local[2] > 2 * BOARD[2]):
                return False
        return True
