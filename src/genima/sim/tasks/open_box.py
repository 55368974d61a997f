"""open_box: a cardboard box whose lid is hinged at the back; lift the lid by its front tab.

Success: the lid is open by at least 50 degrees.
"""

from __future__ import annotations

from genima.sim.tasks import register
from genima.sim.tasks._lid import HingedLidTask
from genima.sim.tasks.base import PoseRange


@register
class OpenBox(HingedLidTask):
    name = "open_box"
    goals = ("open box", "open the box", "lift the lid of the box")
    pose_range = PoseRange(x=(0.52, 0.60), y=(-0.15, 0.15), yaw=(-0.3, 0.3))
