"""open_grill: a kettle barbecue grill on short legs with a domed lid; lift the lid by its handle.

Success: the lid is open by at least 50 degrees.
"""

from __future__ import annotations

from genima.sim.tasks import register
from genima.sim.tasks._lid import HingedLidTask
from genima.sim.tasks.base import FIXED_OBJECT, VISUAL_ONLY, G, PoseRange

LEG = 0.05


@register
class OpenGrill(HingedLidTask):
    name = "open_grill"
    goals = ("open the grill", "lift the lid of the grill", "open the barbecue")
    pose_range = PoseRange(x=(0.52, 0.60), y=(-0.15, 0.15), yaw=(-0.3, 0.3))
    size = (0.22, 0.32, 0.14)
    body_rgba = (0.12, 0.12, 0.13, 1)
    lid_rgba = (0.55, 0.08, 0.06, 1)
    tab_rgba = (0.6, 0.6, 0.62, 1)
    walls = False

    def decorate(self, root, lid) -> None:
        L, W, H = self.size
        root.add_geom(name="open_grill_bowl", type=G.mjGEOM_BOX, size=[L / 2, W / 2, (H - LEG) / 2],
                      pos=[0, 0, LEG + (H - LEG) / 2], rgba=list(self.body_rgba), **FIXED_OBJECT)
        for k, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
            root.add_geom(name=f"open_grill_leg{k}", type=G.mjGEOM_CYLINDER, size=[0.01, LEG / 2, 0],
                          pos=[sx * (L / 2 - 0.02), sy * (W / 2 - 0.02), LEG / 2], rgba=list(self.body_rgba),
                          **FIXED_OBJECT)
        for k in range(5):  # grate bars seen when the lid is open
            root.add_geom(name=f"open_grill_grate{k}", type=G.mjGEOM_CAPSULE, size=[0.003, W / 2 - 0.02, 0],
                          pos=[-L / 2 + 0.04 + k * (L - 0.08) / 4, 0, H + 0.001], quat=[0.7071068, 0.7071068, 0, 0],
                          rgba=[0.65, 0.65, 0.65, 1], **VISUAL_ONLY)
        lid.add_geom(name="open_grill_dome", type=G.mjGEOM_ELLIPSOID, size=[L / 2 - 0.01, W / 2 - 0.02, 0.045],
                     pos=[L / 2, 0, 2 * self.lid_thickness], rgba=list(self.lid_rgba), mass=0.05, **VISUAL_ONLY)
