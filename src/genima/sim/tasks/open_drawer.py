"""open_drawer: a three-drawer cabinet; grasp the middle drawer's handle and pull it open.

Success (as RLBench): the middle drawer's slide joint is out by at least 15 cm.
"""

from __future__ import annotations

import mujoco
import numpy as np

from genima.sim.expert import Waypoint
from genima.sim.tasks import register
from genima.sim.tasks.base import FIXED_OBJECT, G, PoseRange, Task, grasp_rotation

DEPTH, WIDTH, HEIGHT = 0.30, 0.38, 0.52
DRAWER_Z = (0.1, 0.26, 0.42)  # centres of bottom, middle, top drawer fronts
DRAWER_H = 0.155
HANDLE_OUT = 0.045  # handle bar distance in front of the drawer front
OPEN_DISTANCE = 0.15
SETTLE_S = 0.5  # seconds the open hand waits at the bar before closing
CABINET_RGBA = [0.55, 0.38, 0.25, 1]
FRONT_RGBA = [0.72, 0.55, 0.38, 1]
HANDLE_RGBA = [0.75, 0.75, 0.78, 1]
#: The arm's posture at the grasp for the middle of the cabinet's pose range: shoulder and forearm unrotated
#: (joints 1, 3, 5 at 0). The hand points forward along the forearm, so joint 6 is near its singularity (pi):
#: joints 5 and 7 (and, once the drawer is out, 1 and 3) can trade rotation freely, and IK from the default
#: seeds split it differently every episode (grasp joint 5 from -1.8 to +0.4 rad, joint 7 from -0.7 to
#: +2.1 over 16 seeds) -- demonstrations a controller cannot average. Every IK solve of this task starts from
#: and is pulled towards this posture instead.
GRASP_POSTURE = np.array([0.0, 0.7, 0.0, -1.8, 0.0, 3.5, -0.8])
#: The hand's pitch below horizontal at the end of the pull (it grasps at 30 degrees and turns about the bar
#: while pulling), first choice first. The pull's Cartesian path crosses a wrist singularity for some cabinet
#: poses: at 60 degrees for 6 of 30 seeds, at 40 for 1 of 30. But the steeper hand holds the bar better (the
#: expert opened the drawer in all 24 episodes it could plan at 60; with 40 tried first, in 19 of 30), so
#: 40 is the fallback.
PULL_PITCH_DEG = (60.0, 40.0)


@register
class OpenDrawer(Task):
    name = "open_drawer"
    goals = ("open the middle drawer", "pull the middle drawer open", "slide the middle drawer out")
    # The cabinet stands in front of the robot, its front (+x local) facing the robot (yaw ~ pi).
    pose_range = PoseRange(x=(0.80, 0.88), y=(-0.15, 0.15), yaw=(np.pi - 0.35, np.pi + 0.35))
    max_steps = 200

    def build_objects(self, root, spec) -> None:
        box = G.mjGEOM_BOX
        t = 0.01
        for name, size, pos in (
            ("back", [t, WIDTH / 2, HEIGHT / 2], [-DEPTH + t, 0, HEIGHT / 2]),
            ("left", [DEPTH / 2, t, HEIGHT / 2], [-DEPTH / 2, WIDTH / 2 - t, HEIGHT / 2]),
            ("right", [DEPTH / 2, t, HEIGHT / 2], [-DEPTH / 2, -WIDTH / 2 + t, HEIGHT / 2]),
            ("top", [DEPTH / 2, WIDTH / 2, t], [-DEPTH / 2, 0, HEIGHT - t]),
            ("bottom", [DEPTH / 2, WIDTH / 2, t], [-DEPTH / 2, 0, t]),
        ):
            root.add_geom(name=f"cabinet_{name}", type=box, size=size, pos=pos, rgba=CABINET_RGBA, **FIXED_OBJECT)
        for i, label in enumerate(("bottom", "middle", "top")):
            drawer = root.add_body(name=f"drawer_{label}", pos=[0, 0, DRAWER_Z[i]])
            drawer.add_joint(name=f"drawer_{label}_slide", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0],
                             range=[0.0, 0.22], damping=8.0, frictionloss=0.5, armature=0.05)
            w = WIDTH / 2 - 2 * t - 0.003
            h = DRAWER_H / 2 - 0.004
            drawer.add_geom(name=f"drawer_{label}_front", type=box, size=[0.01, w, h], pos=[-0.01, 0, 0],
                            rgba=FRONT_RGBA, **FIXED_OBJECT)
            drawer.add_geom(name=f"drawer_{label}_floor", type=box, size=[(DEPTH - 0.05) / 2, w, 0.005],
                            pos=[-(DEPTH - 0.05) / 2, 0, -h + 0.005], rgba=CABINET_RGBA, **FIXED_OBJECT)
            for side in (-1, 1):
                drawer.add_geom(name=f"drawer_{label}_post{side}", type=box, size=[HANDLE_OUT / 2, 0.006, 0.006],
                                pos=[HANDLE_OUT / 2, side * 0.055, 0], rgba=HANDLE_RGBA, **FIXED_OBJECT)
            drawer.add_geom(name=f"drawer_{label}_handle", type=G.mjGEOM_CAPSULE, size=[0.009, 0.065, 0],
                            pos=[HANDLE_OUT, 0, 0], quat=[0.7071068, 0.7071068, 0, 0], rgba=HANDLE_RGBA,
                            friction=[1.5, 0.01, 0.001], **FIXED_OBJECT)
            drawer.add_site(name=f"drawer_{label}_handle", pos=[HANDLE_OUT, 0, 0], size=[0.005, 0, 0],
                            rgba=[0, 0, 0, 0], group=4)

    def success(self, physics) -> bool:
        return physics.joint_qpos("drawer_middle_slide") >= OPEN_DISTANCE

    def waypoint_options(self, physics) -> list[list[Waypoint]]:
        return [self.waypoints(physics, flip, pitch) for pitch in PULL_PITCH_DEG for flip in (False, True)]

    def waypoints(self, physics, flip: bool = False, pull_pitch_deg: float = PULL_PITCH_DEG[0]) -> list[Waypoint]:
        handle = physics.site_pos("drawer_middle_handle")
        _, R_root = physics.body_pose(self.root)
        out = R_root[:, 0]  # the cabinet's front normal, pointing at the robot
        bar = R_root[:, 1]
        # Approach the bar pitched down (comfortable for the Panda), fingers closing across the bar; while
        # pulling, the hand turns about the bar (the grasp allows it) so the wrist stays inside its range.
        def grasp(pitch_deg: float) -> tuple[np.ndarray, np.ndarray]:
            pitch = np.deg2rad(pitch_deg)
            approach = -np.cos(pitch) * out + np.sin(pitch) * np.array([0.0, 0.0, -1.0])
            finger = np.cross(bar, approach)
            finger *= np.sign(finger[2]) * (-1.0 if flip else 1.0)  # "up-forward": the Panda's natural wrist
            return approach, grasp_rotation(approach, finger)

        approach, R = grasp(30.0)
        _, R_pulled = grasp(pull_pitch_deg)
        pull = 0.20
        posture = GRASP_POSTURE.copy()
        if flip:  # the hand turned half a turn about its axis
            posture[6] += np.pi
        return [
            Waypoint(handle - 0.12 * approach, R, gripper=1.0, duration=2.0, posture=posture),
            Waypoint(handle + 0.005 * approach, R, gripper=1.0, duration=1.0, linear=True, posture=posture),
            # Settle with the hand open before closing: a learned controller lags the demonstration by a few
            # steps, and without the pause it closed the gripper 1-2 cm short of the bar (ours; RLBench's
            # waypoints close at once).
            Waypoint(None, None, gripper=1.0, duration=SETTLE_S),
            Waypoint(None, None, gripper=0.0, duration=0.6),
            Waypoint(handle + pull * out, R_pulled, gripper=0.0, duration=2.0, linear=True, posture=posture),
            Waypoint(None, None, gripper=1.0, duration=0.4),
            Waypoint(handle + pull * out - 0.08 * approach, R_pulled, gripper=1.0, duration=0.8, linear=True,
                     posture=posture),
        ]
