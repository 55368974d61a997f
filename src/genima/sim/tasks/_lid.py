"""Shared base of tasks whose lid is hinged at the back: a body, a lid, a round tab bar on the lid's front edge.

Used by open_box, open_grill and toilet_seat_up. The expert (:class:`HandleTask`) grasps the tab top-down and
moves it on the arc about the hinge while the hand keeps its orientation (the tab rolls in the fingers).
"""

from __future__ import annotations

from typing import ClassVar

import mujoco
import numpy as np

from genima.sim.tasks._articulated import HandleTask
from genima.sim.tasks._furniture import hollow_box
from genima.sim.tasks.base import FIXED_OBJECT, G


class HingedLidTask(HandleTask):
    """Subclasses set the sizes/colours and may add decoration in :meth:`decorate`."""

    #: Body outer size (x depth, y width, z height); the lid covers it, hinged at the back top edge.
    size: ClassVar[tuple[float, float, float]] = (0.22, 0.30, 0.13)
    body_rgba: ClassVar[tuple[float, ...]] = (0.72, 0.55, 0.33, 1)
    lid_rgba: ClassVar[tuple[float, ...]] = (0.78, 0.6, 0.37, 1)
    tab_rgba: ClassVar[tuple[float, ...]] = (0.35, 0.25, 0.15, 1)
    #: Build the body as an open-topped box of walls (False: the subclass builds it in :meth:`decorate`).
    walls: ClassVar[bool] = True
    lid_thickness: ClassVar[float] = 0.006
    success_value = np.deg2rad(50)
    travel = np.deg2rad(70)
    approach_local = (0.0, 0.0, -1.0)  # top-down onto the tab
    finger_local = (1.0, 0.0, 0.0)  # fingers close front-back across the tab bar
    move_duration = 2.5

    @property
    def joint(self) -> str:  # type: ignore[override]
        return f"{self.name}_lid_hinge"

    def build_objects(self, root, spec) -> None:
        L, W, H = self.size
        t = self.lid_thickness
        if self.walls:
            hollow_box(root, self.name, (L, W, H), list(self.body_rgba), open_side="+z", thickness=2 * t)
        lid = root.add_body(name=f"{self.name}_lid", pos=[-L / 2, 0, H])
        lid.add_joint(name=self.joint, type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, -1, 0], range=[0, 2.2],
                      damping=0.5, frictionloss=0.3, armature=0.01)
        lid.add_geom(name=f"{self.name}_lid", type=G.mjGEOM_BOX, size=[L / 2 + 0.005, W / 2 + 0.005, t],
                     pos=[L / 2, 0, t], rgba=list(self.lid_rgba), mass=0.15, **FIXED_OBJECT)
        tab_x, tab_z = L - 0.015, 2 * t + 0.024
        for k, side in enumerate((-1, 1)):
            lid.add_geom(name=f"{self.name}_tab_post{k}", type=G.mjGEOM_BOX, size=[0.006, 0.006, 0.012],
                         pos=[tab_x, side * 0.04, 2 * t + 0.012], rgba=list(self.tab_rgba), mass=0.005, **FIXED_OBJECT)
        lid.add_geom(name=f"{self.name}_tab", type=G.mjGEOM_CAPSULE, size=[0.007, 0.045, 0], pos=[tab_x, 0, tab_z],
                     quat=[0.7071068, 0.7071068, 0, 0], rgba=list(self.tab_rgba), mass=0.005,
                     friction=[1.5, 0.01, 0.001], **FIXED_OBJECT)
        lid.add_site(name=f"{self.name}_handle", pos=[tab_x, 0, tab_z], size=[0.005, 0, 0], rgba=[0, 0, 0, 0],
                     group=4)
        self.decorate(root, lid)

    def decorate(self, root, lid) -> None:
        """Extra geometry that makes the object recognisable (legs, dome, tank...)."""
        return None
