"""Camera contract: projecting a world point with our intrinsics/extrinsics lands where MuJoCo renders it."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from genima.constants import VIEW_ORDER
from genima.sim.config import SimConfig
from genima.sim.env import PandaEnv

SIZE = 96


@pytest.fixture(scope="module")
def env():
    e = PandaEnv("push_button", SimConfig(image_size=SIZE))
    e.reset(seed=0)
    yield e
    e.close()


def _marker_centroid(env, view: int, point: np.ndarray) -> np.ndarray:
    """Render a 6 mm magenta sphere at ``point`` and return the centroid (u, v) of its pixels."""
    m, d = env.physics.model, env.physics.data
    body, geom = m.body("distractor2").id, m.geom("distractor2_geom").id  # a sphere parked under the floor
    assert m.geom_type[geom] == mujoco.mjtGeom.mjGEOM_SPHERE
    m.geom_size[geom, 0] = 0.006
    m.geom_rgba[geom] = [1, 0, 1, 1]
    m.body_pos[body] = point
    mujoco.mj_forward(m, d)
    rgb = env.rig.render(d)[view].astype(int)
    mask = (rgb[..., 0] - rgb[..., 1] > 100) & (rgb[..., 2] - rgb[..., 1] > 100)
    assert mask.sum() >= 3, f"marker not visible in {VIEW_ORDER[view]}"
    v, u = np.nonzero(mask)
    return np.array([u.mean(), v.mean()])


@pytest.mark.parametrize("view", range(len(VIEW_ORDER)))
def test_projection_matches_render(env, view):
    cams = env.cameras()
    cam = cams[view]
    assert cam.name == VIEW_ORDER[view]
    # points in front of the camera, off the optical axis (so a flipped axis would be caught)
    R, t = cam.T_world_from_camera[:3, :3], cam.T_world_from_camera[:3, 3]
    for offset in ([0.03, 0.02, 0.25], [-0.04, 0.03, 0.3], [0.02, -0.05, 0.35]):
        point = t + R @ np.array(offset)
        uv, z = cam.project(point)
        assert z > 0
        found = _marker_centroid(env, view, point)
        np.testing.assert_allclose(found, uv, atol=1.0)


def test_extrinsics_are_rigid_and_opencv(env):
    for cam in env.cameras():
        R = cam.T_world_from_camera[:3, :3]
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-9)
        assert np.linalg.det(R) == pytest.approx(1.0)
    front = env.cameras()[VIEW_ORDER.index("front")]
    # OpenCV: image y points down, so the camera's y axis has a negative world-z component
    assert front.T_world_from_camera[2, 1] < 0


def test_wrist_camera_moves_with_the_hand(env):
    env.reset(seed=0)
    before = env.cameras()[VIEW_ORDER.index("wrist")].T_world_from_camera.copy()
    fixed_before = env.cameras()[VIEW_ORDER.index("front")].T_world_from_camera.copy()
    q = env.physics.joint_positions
    q[0] += 0.3
    obs = None
    for _ in range(10):
        obs, *_ = env.step(np.concatenate([q, [1.0]]))
    after = obs["cameras"][VIEW_ORDER.index("wrist")].T_world_from_camera
    assert np.linalg.norm(after[:3, 3] - before[:3, 3]) > 0.05
    np.testing.assert_allclose(obs["cameras"][VIEW_ORDER.index("front")].T_world_from_camera, fixed_before)
