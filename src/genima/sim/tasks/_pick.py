"""Shared expert for tasks that grasp a loose object top-down and lift it, and optionally place it.

Used by pick_up_cup, take_lid_off_saucepan, put_rubbish_in_bin, phone_on_base, put_knife_on_board and
basketball_in_hoop (one code path, parameterised per task). Placing tasks define a site ``<root>_place``
on the fixed root body: the object is carried above it, lowered to ``place_height`` above it and released.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from genima.sim.expert import Waypoint
from genima.sim.geometry import yaw_quat
from genima.sim.tasks.base import TOP_DOWN, Task, grasp_rotation

UP = np.array([0.0, 0.0, 1.0])


class PickTask(Task):
    """Grasp site ``<root>_grasp`` of the free body ``<root>_object`` and lift it by ``lift``."""

    #: Where the loose object starts (x, y, yaw on the table); the fixed root body (if any) stays put.
    object_range: ClassVar = None
    object_z: ClassVar[float] = 0.0
    lift: ClassVar[float] = 0.18
    #: Horizontal move after lifting, in the object's start frame (x, y); zero = just lift.
    carry: ClassVar[tuple[float, float]] = (0.0, 0.0)
    #: Finger closing axis in the object's frame (perpendicular to e.g. the cup's handle).
    finger_local: ClassVar[tuple[float, float, float]] = (0.0, 1.0, 0.0)
    grasp_below: ClassVar[float] = 0.0
    #: Placing: height of the grasp point above ``<root>_place`` at release (None: no placing).
    place_height: ClassVar[float | None] = None
    #: Object-frame point (relative to the grasp) that should end up above ``<root>_place`` (long objects).
    place_offset: ClassVar[tuple[float, float]] = (0.0, 0.0)
    #: Keep the loose object at least this far (xy) from the root fixture at reset.
    min_separation: ClassVar[float] = 0.15

    @property
    def object(self) -> str:
        return f"{self.root}_object"

    def randomize(self, physics, rng) -> None:
        super().randomize(physics, rng)
        root_xy = physics.model.body_pos[physics.model.body(self.root).id][:2].copy()
        for _ in range(100):
            pos, yaw = (self.object_range or self.pose_range).sample(rng)
            if self.object_range is None or np.linalg.norm(pos[:2] - root_xy) >= self.min_separation:
                break
        pos[2] = self.object_z
        if self.object_range is None:  # the object sits on the root body (a lid on its pan)
            pos[:2] = physics.model.body_pos[physics.model.body(self.root).id][:2]
        physics.set_free_body(self.object, pos, yaw_quat(yaw))
        self.start_z = None

    def object_geoms(self, model) -> list[int]:
        obj = model.body(self.object).id
        return sorted(set(super().object_geoms(model)) | {g for g in range(model.ngeom) if model.geom_bodyid[g] == obj})

    def object_height(self, physics) -> float:
        return float(physics.body_pose(self.object)[0][2])

    def waypoints(self, physics) -> list[Waypoint]:
        grasp = physics.site_pos(f"{self.root}_grasp") - self.grasp_below * UP
        _, R_obj = physics.body_pose(self.object)
        R = grasp_rotation(TOP_DOWN, R_obj @ np.asarray(self.finger_local), reference=physics.tcp_pose()[1])
        lifted = grasp + self.lift * UP
        moves = [Waypoint(lifted, R, 0.0, 1.5, linear=True)]
        if any(self.carry):
            carried = lifted + R_obj @ np.array([*self.carry, 0.0])
            moves.append(Waypoint(carried, R, 0.0, 1.5, linear=True))
        if self.place_height is not None:
            place = physics.site_pos(f"{self.root}_place") - R_obj @ np.array([*self.place_offset, 0.0])
            above = place + max(self.place_height + 0.06, lifted[2] - place[2]) * UP
            release = place + self.place_height * UP
            moves += [Waypoint(above, R, 0.0, 2.0), Waypoint(release, R, 0.0, 1.0, linear=True),
                      Waypoint(None, None, 1.0, 0.5), Waypoint(release + 0.08 * UP, R, 1.0, 0.8, linear=True)]
            return [Waypoint(grasp + 0.10 * UP, R, 1.0, 2.0), Waypoint(grasp, R, 1.0, 1.0, linear=True),
                    Waypoint(None, None, 0.0, 0.6), *moves]
        return [
            Waypoint(grasp + 0.10 * UP, R, 1.0, 2.0),
            Waypoint(grasp, R, 1.0, 1.0, linear=True),
            Waypoint(None, None, 0.0, 0.6),
            *moves,
            Waypoint(None, None, 0.0, 0.3),
        ]
