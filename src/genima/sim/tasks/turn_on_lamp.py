"""turn_on_lamp: a desk lamp with a push button on its base; press it and the bulb lights up.

Success: the button was pushed in by at least 7 mm (the lamp then stays on for the rest of the episode).
"""

from __future__ import annotations

import mujoco
import numpy as np

from genima.sim.tasks import register
from genima.sim.tasks._press import PressTask
from genima.sim.tasks.base import FIXED_OBJECT, VISUAL_ONLY, G, PoseRange

BULB_OFF = [0.85, 0.85, 0.8, 1]
BULB_ON = [1.0, 0.95, 0.3, 1]


@register
class TurnOnLamp(PressTask):
    name = "turn_on_lamp"
    goals = ("turn on the light", "switch on the lamp", "press the lamp's button to turn it on")
    # The button side faces the robot (yaw ~ pi), the pole stands behind it.
    pose_range = PoseRange(x=(0.45, 0.62), y=(-0.22, 0.22), yaw=(np.pi - 0.5, np.pi + 0.5))
    joint = "turn_on_lamp_button"
    success_value = -0.007
    finger_local = (0.0, 1.0, 0.0)  # the hand's long side across, away from the lamp's pole

    def build_objects(self, root, spec) -> None:
        dark = [0.15, 0.17, 0.2, 1]
        root.add_geom(name="turn_on_lamp_base", type=G.mjGEOM_CYLINDER, size=[0.08, 0.015, 0], pos=[0, 0, 0.015],
                      rgba=dark, **FIXED_OBJECT)
        root.add_geom(name="turn_on_lamp_pole", type=G.mjGEOM_CAPSULE, size=[0.01, 0.12, 0],
                      pos=[-0.05, 0, 0.15], rgba=dark, **FIXED_OBJECT)
        root.add_geom(name="turn_on_lamp_arm", type=G.mjGEOM_CAPSULE, size=[0.008, 0.06, 0],
                      pos=[-0.01, 0, 0.27], quat=[0.7071068, 0, 0.7071068, 0], rgba=dark, **VISUAL_ONLY)
        root.add_geom(name="turn_on_lamp_shade", type=G.mjGEOM_CYLINDER, size=[0.05, 0.03, 0], pos=[0.05, 0, 0.25],
                      rgba=[0.2, 0.45, 0.35, 1], **VISUAL_ONLY)
        root.add_geom(name="turn_on_lamp_bulb", type=G.mjGEOM_SPHERE, size=[0.025, 0, 0], pos=[0.05, 0, 0.215],
                      rgba=BULB_OFF, **VISUAL_ONLY)
        button = root.add_body(name="turn_on_lamp_button_body", pos=[0.035, 0, 0.03])
        button.add_joint(name=self.joint, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1], range=[-0.012, 0],
                         stiffness=300, damping=5, armature=0.01)
        button.add_geom(name="turn_on_lamp_button", type=G.mjGEOM_CYLINDER, size=[0.02, 0.008, 0],
                        pos=[0, 0, 0.008], rgba=[0.8, 0.1, 0.1, 1], mass=0.01, **FIXED_OBJECT)
        button.add_site(name="turn_on_lamp_press", pos=[0, 0, 0.016], size=[0.005, 0, 0], rgba=[0, 0, 0, 0], group=4)

    def success(self, physics) -> bool:
        self.pressed = getattr(self, "pressed", False) or super().success(physics)
        return self.pressed

    def after_step(self, physics) -> None:
        """Light the bulb once the button has been pressed."""
        if self.success(physics):
            physics.model.geom_rgba[physics.model.geom("turn_on_lamp_bulb").id] = BULB_ON
