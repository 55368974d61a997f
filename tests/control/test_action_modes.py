"""Action modes (paper Fig. 4): the encodings invert exactly (absolute, delta) or through IK (end effector), the
dataset serves chunks in the mode, and a controller trained in a mode still predicts absolute joint targets."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from genima.control.action_modes import ACTION_MODES, _reference_quaternion, decode, encode, pose_vectors, tcp_poses
from genima.control.dataset import ControllerDataset
from genima.sim.robot import HOME_QPOS

from .helpers import GOALS, make_controller_store


def _chunk(seed: int = 0, k: int = 20) -> tuple[np.ndarray, np.ndarray]:
    """A smooth joint trajectory from near the ready pose, as (current joints, absolute action chunk)."""
    g = np.random.default_rng(seed)
    q0 = HOME_QPOS + g.normal(0, 0.1, 7)
    arm = q0 + np.cumsum(g.normal(0, 0.03, (k, 7)), axis=0)
    return q0, np.concatenate([arm, (np.arange(k) < k // 2)[:, None].astype(float)], axis=1)


@pytest.mark.parametrize("mode", ["absolute", "delta"])
def test_joint_modes_invert_exactly(mode: str) -> None:
    q0, actions = _chunk()
    encoded = encode(actions, q0, mode)
    np.testing.assert_allclose(decode(encoded, q0, mode), actions, atol=1e-12)
    if mode == "delta":
        np.testing.assert_allclose(encoded[0, :7], actions[0, :7] - q0)  # the first step from the current joints
        np.testing.assert_allclose(encoded[1:, :7], np.diff(actions[:, :7], axis=0))


def test_a_delta_error_accumulates_along_the_chunk() -> None:
    q0, actions = _chunk()
    encoded = encode(actions, q0, "delta")
    encoded[:, :7] += 0.01  # the same small error in every step
    drift = np.abs(decode(encoded, q0, "delta")[:, :7] - actions[:, :7]).mean(1)
    np.testing.assert_allclose(drift, 0.01 * np.arange(1, len(actions) + 1), rtol=1e-9)


def test_end_effector_poses_reach_through_ik() -> None:
    for seed in range(3):
        q0, actions = _chunk(seed)
        encoded = encode(actions, q0, "end_effector")
        assert encoded.shape == actions.shape
        np.testing.assert_allclose(np.linalg.norm(encoded[:, 3:7], axis=1), 1.0, atol=1e-9)
        assert (encoded[:, 3:7] @ _reference_quaternion() >= 0).all()  # one hemisphere: continuous
        decoded = decode(encoded, q0, "end_effector")
        np.testing.assert_array_equal(decoded[:, 7], actions[:, 7])  # the gripper passes through
        want, got = tcp_poses(actions[:, :7]), tcp_poses(decoded[:, :7])
        assert np.linalg.norm(got[:, :3, 3] - want[:, :3, 3], axis=1).max() < 1e-3  # under a millimetre
        angle = (Rotation.from_matrix(got[:, :3, :3]) * Rotation.from_matrix(want[:, :3, :3]).inv()).magnitude()
        assert angle.max() < 1e-2


def test_an_unknown_mode_is_refused() -> None:
    q0, actions = _chunk()
    with pytest.raises(ValueError, match="unknown action mode 'polar'"):
        encode(actions, q0, "polar")
    assert ACTION_MODES == ("absolute", "delta", "end_effector")


def test_the_dataset_serves_chunks_in_the_mode(tmp_path: Path) -> None:
    make_controller_store(tmp_path / "c", episodes=1, steps=12)
    goals = {g: np.zeros(4, np.float32) for g in GOALS}
    absolute = ControllerDataset(tmp_path / "c", [k for k in _keys(tmp_path / "c")], 5, goals)
    delta = ControllerDataset(tmp_path / "c", _keys(tmp_path / "c"), 5, goals, action_mode="delta")
    pose = ControllerDataset(tmp_path / "c", _keys(tmp_path / "c"), 5, goals, action_mode="end_effector")
    for i in (0, 4, 11):  # the last one is padded past the episode's end
        a, d, p = absolute[i], delta[i], pose[i]
        joints = a["joints"].numpy().astype(np.float64)
        np.testing.assert_allclose(joints + np.cumsum(d["actions"].numpy()[:, :7], axis=0),
                                   a["actions"].numpy()[:, :7], atol=1e-5)
        np.testing.assert_allclose(p["actions"].numpy()[:, :7], pose_vectors(a["actions"].numpy()[:, :7]), atol=1e-5)
        np.testing.assert_array_equal(p["mask"].numpy(), a["mask"].numpy())


def _keys(root: Path) -> list:
    from genima.data.store import EpisodeStore

    return EpisodeStore(root).keys()


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["delta", "end_effector"])
def test_a_controller_trained_in_a_mode_predicts_absolute_joint_targets(tmp_path: Path, mode: str) -> None:
    from genima.control.config import TrainControllerConfig
    from genima.control.policy import Controller
    from genima.control.train import run
    from genima.data.windows import action_chunk
    from genima.training import TrainerConfig
    from genima.training.config import TrackingConfig

    from .helpers import tiny_controller_config

    store = make_controller_store(tmp_path / "targets" / "controller", episodes=1)
    ctl = tiny_controller_config("act")
    ctl.action_mode = mode
    ctl.augment.enabled = False
    ctl.act.dropout = ctl.act.proprio_dropout = 0.0
    ctl.optim.lr = ctl.optim.backbone_lr = 3e-3
    trainer = TrainerConfig(accelerator="cpu", devices="1", max_steps=150, batch_size=10, checkpoint_every_n_steps=150,
                            val_every_n_steps=150, tracking=TrackingConfig(wandb="disabled", local="none"))
    assert run(TrainControllerConfig(data=str(tmp_path / "targets"), out_dir=str(tmp_path / "ckpt"), val_fraction=0.0,
                                     controller=ctl, trainer=trainer)) == 0
    controller = Controller.from_pretrained(tmp_path / "ckpt" / "checkpoints" / "last")
    assert controller.config.action_mode == mode
    meta, arrays = store.read(store.keys()[0])
    err = []
    for t in range(0, len(arrays["actions"]), 3):
        chunk, mask = action_chunk(arrays["actions"], t, ctl.chunk_size)
        pred = controller.predict(arrays["views"][t], arrays["joint_positions"][t], arrays["gripper_open"][t],
                                  meta["goal"])
        assert pred.shape == (ctl.chunk_size, 8) and np.isfinite(pred).all()
        if mode == "delta":
            err.append(np.abs(pred[mask, :7] - chunk[mask, :7]).mean())
        else:  # a 7-joint arm reaches a pose many ways: compare where the tool goes
            err.append(np.linalg.norm(tcp_poses(pred[mask, :7])[:, :3, 3] - tcp_poses(chunk[mask, :7])[:, :3, 3],
                                      axis=1).mean())
    spread = np.abs(np.diff(arrays["actions"][:, :7], axis=0)).sum(0).mean()
    assert np.mean(err) < (0.3 * spread if mode == "delta" else 0.05), err
