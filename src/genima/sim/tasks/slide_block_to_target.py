"""slide_block_to_target: push the red block across the table onto the green target square.

Success: the block's centre is within 3 cm of the target's centre.
"""

from __future__ import annotations

import numpy as np

from genima.sim.expert import Waypoint
from genima.sim.geometry import yaw_quat
from genima.sim.tasks import register
from genima.sim.tasks.base import LOOSE_OBJECT, TOP_DOWN, VISUAL_ONLY, G, PoseRange, Task, grasp_rotation

HALF = 0.025
DISTANCE = (0.13, 0.18)


@register
class SlideBlockToTarget(Task):
    name = "slide_block_to_target"
    goals = ("slide the block to target", "push the red block onto the green square",
             "slide the red block onto the target")
    pose_range = PoseRange(x=(0.55, 0.65), y=(-0.18, 0.18), yaw=(-0.6, 0.6))

    @property
    def block(self) -> str:
        return f"{self.root}_block"

    def build_objects(self, root, spec) -> None:
        root.add_geom(name="slide_block_target", type=G.mjGEOM_BOX, size=[0.05, 0.05, 0.0008], pos=[0, 0, 0.0008],
                      rgba=[0.1, 0.65, 0.2, 1], **VISUAL_ONLY)
        block = spec.worldbody.add_body(name=self.block)
        block.add_freejoint(name=f"{self.block}_free")
        block.add_geom(name="slide_block_block", type=G.mjGEOM_BOX, size=[HALF, HALF, HALF], rgba=[0.8, 0.1, 0.1, 1],
                       mass=0.1, friction=[0.4, 0.005, 0.0001], **LOOSE_OBJECT)

    def randomize(self, physics, rng) -> None:
        """The target is placed from ``pose_range``; the block starts on the robot's side of it, the push
        direction being the target yaw."""
        super().randomize(physics, rng)
        target = physics.model.body_pos[physics.model.body(self.root).id].copy()
        yaw = float(np.arctan2(*physics.model.body_quat[physics.model.body(self.root).id][[3, 0]]) * 2)
        push = np.array([np.cos(yaw), np.sin(yaw), 0.0])
        start = target - rng.uniform(*DISTANCE) * push
        start[2] = HALF + 0.001
        physics.set_free_body(self.block, start, yaw_quat(yaw + rng.uniform(-0.2, 0.2)))

    def object_geoms(self, model) -> list[int]:
        obj = model.body(self.block).id
        return sorted(set(super().object_geoms(model)) | {g for g in range(model.ngeom) if model.geom_bodyid[g] == obj})

    def success(self, physics) -> bool:
        block, _ = physics.body_pose(self.block)
        target = physics.model.body_pos[physics.model.body(self.root).id]
        return bool(np.linalg.norm(block[:2] - target[:2]) <= 0.03)

    def waypoints(self, physics) -> list[Waypoint]:
        block, _ = physics.body_pose(self.block)
        target = physics.model.body_pos[physics.model.body(self.root).id].copy()
        push = target - block
        push[2] = 0.0
        push /= np.linalg.norm(push)
        R = grasp_rotation(TOP_DOWN, push, reference=physics.tcp_pose()[1])
        z = np.array([0.0, 0.0, 1.0])
        start = block - (HALF + 0.035) * push
        start[2] = 0.03
        end = target - (HALF + 0.008) * push
        end[2] = 0.03
        return [
            Waypoint(None, None, 0.0, 0.4),
            Waypoint(start + 0.1 * z, R, 0.0, 2.0),
            Waypoint(start, R, 0.0, 0.8, linear=True),
            Waypoint(end, R, 0.0, 2.0, linear=True),
            Waypoint(end + 0.1 * z, R, 0.0, 0.8, linear=True),
        ]
