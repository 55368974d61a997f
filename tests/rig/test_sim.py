"""The real-robot path on simulator-made "real-like" data: sim demos written out as a calibration file and a
recording without anything only the simulator knows, rendered through the calibration, give the training data
of rendering the sim demos themselves.

The rendered training data is the same: the static cameras' bit for bit; the wrist camera, which the
calibration computes from the recorded joints and the simulator takes from MuJoCo after its forward pass, to
floating-point rounding (its pose within 1e-6 m, the spheres drawn with it the same pixels but for about one in
5,000, at their edges).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

# Imported before any GL context exists: importing torchvision (it loads triton) after MuJoCo has rendered through
# EGL crashes the process here, and the last test trains a controller after the fixture has rendered demos.
import torchvision  # noqa: F401

from genima.cli import main
from genima.data.schema import EpisodeKey
from genima.data.store import EpisodeStore
from genima.rig.calibration import load_calibration
from genima.rig.recording import RECORDED_ARRAYS, RECORDED_KIND
from genima.targets.config import VARIANTS
from genima.targets.tiling import untile

SIZE, VIEW, K = 32, 32, 4
STATIC = slice(1, 4)  # front, right_shoulder, left_shoulder in VIEW_ORDER; the wrist is view 0


@pytest.fixture(scope="module")
def rehearsal(tmp_path_factory) -> Path:
    """Sim demos, their real-like recording + calibration, and both rendered."""
    root = tmp_path_factory.mktemp("real_like")
    assert main(["collect", "tasks=[push_button,open_drawer]", "episodes_per_task=1", "workers=1",
                 f"sim.image_size={SIZE}", f"out_dir={root / 'sim'}"]) == 0
    assert main(["rig", "from-sim", f"demos={root / 'sim'}", f"out_dir={root / 'real'}"]) == 0
    common = [f"K={K}", f"view_size={VIEW}", "workers=1"]
    assert main(["render", f"demos={root / 'sim'}", f"out_dir={root / 'targets_sim'}", *common]) == 0
    assert main(["render", f"demos={root / 'real' / 'demos'}", f"calibration={root / 'real' / 'calibration.yaml'}",
                 f"out_dir={root / 'targets_real'}", *common]) == 0
    return root


@pytest.mark.slow
def test_the_recording_holds_only_what_a_robot_logs(rehearsal):
    real = EpisodeStore(rehearsal / "real" / "demos")
    assert real.info.kind == RECORDED_KIND and real.info.cameras == []
    sim = EpisodeStore(rehearsal / "sim")
    assert real.keys() == sim.keys()
    for key in real:
        meta, arrays = real.read(key)
        assert sorted(arrays) == sorted(RECORDED_ARRAYS)
        assert set(meta) == {"task", "goal", "success", "fps"}  # no seed, variation or perturbation
        sim_meta, sim_arrays = sim.read(key)
        assert meta["goal"] == sim_meta["goal"]
        for name in RECORDED_ARRAYS:
            assert np.array_equal(arrays[name], sim_arrays[name])
    rig = load_calibration(rehearsal / "real" / "calibration.yaml")
    assert [c.mount for c in rig.cameras] == ["hand", "", "", ""] and rig.image_size == (SIZE, SIZE)
    assert main(["data", "validate", str(rehearsal / "real" / "demos")]) == 0


@pytest.mark.slow
def test_rendered_training_data_is_that_of_the_sim_demos(rehearsal):
    for variant in VARIANTS:
        sim = EpisodeStore(rehearsal / "targets_sim" / variant)
        real = EpisodeStore(rehearsal / "targets_real" / variant)
        assert real.keys() == sim.keys() and real.info.kind == sim.info.kind
        assert real.info.cameras[1:] == sim.info.cameras[1:]  # static cameras, at the output size
        for key in sim:
            sim_meta, a = sim.read(key)
            real_meta, b = real.read(key)
            for k in ("task", "goal", "prompt", "K", "source_episode", "success", "fps"):
                assert real_meta.get(k) == sim_meta.get(k), (variant, k)
            assert sorted(a) == sorted(b)
            for name in a:
                x, y = a[name], b[name]
                assert x.shape == y.shape and x.dtype == y.dtype, (variant, name)
                if name in ("observation", "target"):  # tiled views
                    x, y = np.stack([untile(i) for i in x]), np.stack([untile(i) for i in y])
                if name in ("observation", "target", "views", "sphere_uv", "sphere_visible"):  # per view
                    assert np.array_equal(x[:, STATIC], y[:, STATIC]), (variant, key, name)
                    if name == "sphere_uv":  # the wrist's sphere centres: to rounding
                        seen = a["sphere_visible"][:, 0].astype(bool)
                        assert np.abs(x[:, 0] - y[:, 0])[seen].max() < 1e-3, (variant, key)
                    else:
                        assert (x[:, 0] != y[:, 0]).any(-1).mean() < 1e-3, (variant, key, name)
                else:
                    assert np.array_equal(x, y), (variant, key, name)


@pytest.mark.slow
def test_the_wrist_camera_is_computed_from_the_joints(rehearsal):
    """Against MuJoCo's camera for the recorded joints (the geometry of the calibration), and against the
    simulator's recorded wrist poses."""
    import mujoco

    from genima.sim.config import SimConfig
    from genima.sim.env import PandaEnv

    rig = load_calibration(rehearsal / "real" / "calibration.yaml")
    physics = PandaEnv("push_button", SimConfig(image_size=SIZE), render=False).physics
    wrist = physics.model.camera("wrist").id
    sim = EpisodeStore(rehearsal / "sim")
    for key in sim:
        arrays = sim.read(key)[1]
        q, recorded = arrays["joint_positions"], arrays["camera_extrinsics"]
        computed = rig.extrinsics(q)
        assert np.array_equal(computed[:, STATIC], recorded[:, STATIC])
        for t in range(0, len(q), 7):
            physics.data.qpos[physics.arm_qpos] = q[t]
            mujoco.mj_kinematics(physics.model, physics.data)
            mujoco.mj_camlight(physics.model, physics.data)
            np.testing.assert_allclose(computed[t, 0, :3, 3], physics.data.cam_xpos[wrist], atol=1e-5)
            R = physics.data.cam_xmat[wrist].reshape(3, 3) @ np.diag([1.0, -1.0, -1.0])  # MuJoCo -> OpenCV axes
            np.testing.assert_allclose(computed[t, 0, :3, :3], R, atol=1e-5)
        gap = np.linalg.norm(computed[:, 0, :3, 3] - recorded[:, 0, :3, 3], axis=-1)
        assert gap.max() < 1e-6  # the recorded wrist camera is that of the recorded joints (float32 kinematics)


@pytest.mark.slow
def test_demos_whose_static_cameras_move_are_refused(rehearsal, tmp_path):
    """perturb=camera_pose moves the cameras per episode; a calibration file cannot describe that."""
    import shutil

    src = EpisodeStore(rehearsal / "sim")
    shutil.copy(src.root / "dataset.json", tmp_path / "dataset.json")
    moved = EpisodeStore(tmp_path)
    key = EpisodeKey("push_button", 0)
    meta, arrays = src.read(key)
    arrays["camera_extrinsics"][:, 2, 0, 3] += 0.01
    static = {"camera_intrinsics": arrays.pop("camera_intrinsics")}
    moved.write(key, meta, arrays, static)
    assert main(["rig", "from-sim", f"demos={tmp_path}", f"out_dir={tmp_path / 'out'}"]) == 1


class SimRobot:
    """The simulator behind the robot loop's interface, as a real robot's driver would be."""

    def __init__(self, task: str, seed: int):
        from genima.evaluate.env import make_eval_env
        from genima.sim.config import SimConfig

        self.env = make_eval_env(task, SimConfig(image_size=SIZE))
        self.obs = self.env.reset(seed)

    def observe(self):
        from genima.serve.robot_loop import RobotObservation

        return RobotObservation(self.obs.views, self.obs.joint_positions, self.obs.gripper_open)

    def command(self, action: np.ndarray) -> None:
        self.obs = self.env.step(action)


@pytest.mark.slow
def test_train_serve_and_drive_the_rehearsal_rig(rehearsal):
    """The rest of docs/reference/real_robot.md on the real-like data: a controller trained on the targets rendered
    through the calibration, served with that calibration, driving the robot through the example loop."""
    from control.helpers import train_tiny_controller
    from genima.serve.client import GenimaClient
    from genima.serve.config import ServeConfig
    from genima.serve.robot_loop import run_robot_loop
    from genima.serve.server import ServerThread, build_server

    ckpt = train_tiny_controller(rehearsal, "rgb", data=rehearsal / "targets_real")
    cfg = ServeConfig(agent="act", controller_checkpoint=str(ckpt), port=0,
                      calibration=str(rehearsal / "real" / "calibration.yaml"))
    robot = SimRobot("open_drawer", seed=1_000_000)
    with ServerThread(build_server(cfg)) as url, GenimaClient(url) as client:
        assert client.server["image_size"] == [SIZE, SIZE] and client.server["cameras_from_rig"]
        result = run_robot_loop(client, robot, robot.obs.goal, task="open_drawer", max_steps=6, execution_horizon=4,
                                control_hz=0)
    robot.env.close()
    assert result.steps == 6 and result.queries == 2 and robot.obs.step == 6
