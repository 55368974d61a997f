"""push_button: press the coloured push button on its grey base (a spring-loaded plunger).

Success: the button is pushed in by at least 7 mm.
"""

from __future__ import annotations

import mujoco

from genima.sim.tasks import register
from genima.sim.tasks._press import PressTask
from genima.sim.tasks.base import FIXED_OBJECT, G, PoseRange


@register
class PushButton(PressTask):
    name = "push_button"
    goals = ("push the maroon button", "press the maroon button", "push down the maroon button")
    pose_range = PoseRange(x=(0.40, 0.62), y=(-0.25, 0.25), yaw=(-0.6, 0.6))
    joint = "push_button_plunger"
    success_value = -0.007

    def build_objects(self, root, spec) -> None:
        root.add_geom(name="push_button_base", type=G.mjGEOM_BOX, size=[0.05, 0.05, 0.02], pos=[0, 0, 0.02],
                      rgba=[0.35, 0.35, 0.38, 1], **FIXED_OBJECT)
        button = root.add_body(name="push_button_button", pos=[0, 0, 0.04])
        button.add_joint(name=self.joint, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1], range=[-0.015, 0],
                         stiffness=300, springref=0.0, damping=5, armature=0.01)
        button.add_geom(name="push_button_cap", type=G.mjGEOM_CYLINDER, size=[0.03, 0.012, 0], pos=[0, 0, 0.012],
                        rgba=[0.55, 0.05, 0.1, 1], mass=0.02, **FIXED_OBJECT)
        button.add_site(name="push_button_press", pos=[0, 0, 0.024], size=[0.005, 0, 0], rgba=[0, 0, 0, 0], group=4)
