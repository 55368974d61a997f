"""Shared base of tasks with a door on a vertical hinge at the object's front: a door, a vertical handle bar.

Used by open_door, open_microwave and open_washer. The expert (:class:`HandleTask`) grasps the bar from the
front, pitched down, and pulls it on the arc about the hinge; the round bar is parallel to the hinge, so it
rolls in the closed fingers while the hand turns only by ``turn_hand`` of the door's rotation.

Root frame: +x is the object's front (it faces the robot at yaw ~ pi); the closed door lies on the plane x = 0
(its panel spans x in [0, 2 DOOR_T]), so the cabinet or frame behind it ends at x = 0.
``hinge_side`` +1 puts the hinge at the door's +y edge (the robot's right at yaw pi), -1 at its -y edge.
"""

from __future__ import annotations

from typing import ClassVar

import mujoco

from genima.sim.tasks._articulated import HandleTask
from genima.sim.tasks._furniture import handle_bar
from genima.sim.tasks.base import FIXED_OBJECT, G

DOOR_T = 0.008  # half thickness of the door panel


class HingedDoorTask(HandleTask):
    """Subclasses set the door's size and place, colours, and build the rest in :meth:`decorate`."""

    #: Door width (hinge to free edge) and height; for a round door the width is the diameter.
    door_size: ClassVar[tuple[float, float]] = (0.28, 0.24)
    #: The door's centre on the front face (local y, z).
    door_center: ClassVar[tuple[float, float]] = (0.0, 0.25)
    hinge_side: ClassVar[int] = 1
    round_door: ClassVar[bool] = False
    door_rgba: ClassVar[tuple[float, ...]] = (0.3, 0.3, 0.32, 1)
    #: Handle bar: distance of the bar from the door's free edge, half length, standoff from the door.
    handle_inset: ClassVar[float] = 0.03
    handle_half_length: ClassVar[float] = 0.06
    handle_standoff: ClassVar[float] = 0.04
    #: Where the hand grasps the bar, as a fraction of its half length above its centre. The steeply pitched
    #: hand meets a vertical bar almost along its approach: a long bar grasped in the middle reaches the palm.
    grasp_offset: ClassVar[float] = 0.0
    approach_local = (-1.0, 0.0, 0.0)  # towards the front face
    finger_local = (0.0, 1.0, 0.0)  # fingers close across the vertical bar
    #: Steeply pitched: a level hand at handle height needs joint 6 past its limit as the door is pulled.
    pitch_down = 65.0
    move_duration = 3.0

    @property
    def joint(self) -> str:  # type: ignore[override]
        return f"{self.name}_door_hinge"

    def build_objects(self, root, spec) -> None:
        width, height = self.door_size
        yc, zc = self.door_center
        side = self.hinge_side
        door = root.add_body(name=f"{self.name}_door", pos=[DOOR_T, yc + side * width / 2, zc])
        # opening swings the free edge towards +x (the robot) for either hinge side
        door.add_joint(name=self.joint, type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, side], range=[0, 2.0],
                       damping=0.3, frictionloss=0.2, armature=0.01)
        panel = [0, -side * width / 2, 0]
        if self.round_door:
            door.add_geom(name=f"{self.name}_door", type=G.mjGEOM_CYLINDER, size=[width / 2, DOOR_T, 0], pos=panel,
                          quat=[0.7071068, 0, 0.7071068, 0], rgba=list(self.door_rgba), mass=0.3, **FIXED_OBJECT)
        else:
            door.add_geom(name=f"{self.name}_door", type=G.mjGEOM_BOX, size=[DOOR_T, width / 2, height / 2],
                          pos=panel, rgba=list(self.door_rgba), mass=0.3, **FIXED_OBJECT)
        handle_bar(door, self.name, center=[DOOR_T, -side * (width - self.handle_inset), 0], along="z",
                   half_length=self.handle_half_length, standoff=self.handle_standoff)
        if self.grasp_offset:
            spec.site(f"{self.name}_handle").pos[2] += self.grasp_offset * self.handle_half_length
        self.decorate(root, door)

    def decorate(self, root, door) -> None:
        """The object around the door (cabinet, frame, drum...), in the root frame; door-local extras on ``door``."""
        return None

    @staticmethod
    def door_quat() -> list[float]:
        """Quaternion turning a cylinder's axis (z) to the front normal (x), for round parts on the front."""
        return [0.7071068, 0, 0.7071068, 0]

