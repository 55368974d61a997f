"""`genima eval actions` on a tiny controller trained here: the held-out episodes of its own split, scored
open loop against the recorded actions."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from genima.cli import main
from genima.control.config import TrainControllerConfig
from genima.control.policy import Controller
from genima.control.train import run, split_episodes
from genima.training import TrainerConfig
from genima.training.config import TrackingConfig

from .helpers import make_controller_store, tiny_controller_config

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _train(tmp_path: Path, val_fraction: float) -> Path:
    make_controller_store(tmp_path / "targets" / "controller", episodes=3)
    out = tmp_path / f"ckpt-{val_fraction}"
    trainer = TrainerConfig(accelerator="cpu", devices="1", max_steps=4, batch_size=4, checkpoint_every_n_steps=4,
                            val_every_n_steps=4, tracking=TrackingConfig(wandb="disabled", local="none"))
    assert run(TrainControllerConfig(data=str(tmp_path / "targets"), out_dir=str(out), val_fraction=val_fraction,
                                     controller=tiny_controller_config("act"), trainer=trainer)) == 0
    return out


def test_scores_the_held_out_episodes_against_their_recorded_actions(tmp_path: Path) -> None:
    ckpt = _train(tmp_path, 0.34)
    assert main(["eval", "actions", f"checkpoint={ckpt}", f"out_dir={tmp_path / 'ea'}", "max_frames=100"]) == 0
    result = json.loads((tmp_path / "ea" / "action_error.json").read_text())
    store_root = tmp_path / "targets" / "controller"
    from genima.data.store import EpisodeStore

    store = EpisodeStore(store_root)
    _, held_out = split_episodes(store.keys(), 0.34, 0)
    assert result["episodes"] == len(held_out) == 1 and result["frames"] == 10  # every frame of the one episode
    # the first frame's first-action error, recomputed here, is part of the reported mean
    controller = Controller.load(ckpt)
    meta, arrays = store.read(held_out[0])
    errors = []
    for t in range(10):
        predicted = controller.predict(arrays["views"][t], arrays["joint_positions"][t],
                                       float(arrays["gripper_open"][t]), meta["goal"])
        errors.append(np.abs(predicted[0, :7] - arrays["actions"][t, :7]).mean())
    assert result["joint_error_rad"]["first_action_mean"] == pytest.approx(np.mean(errors), rel=1e-6)
    assert result["joint_error_rad"]["chunk_mean"] > 0 and 0 <= result["gripper_accuracy"] <= 1
    assert set(result["per_task_chunk_error_rad"]) == {"open_drawer"}


def test_a_training_without_held_out_episodes_is_refused_by_name(tmp_path: Path,
                                                                  capsys: pytest.CaptureFixture[str]) -> None:
    ckpt = _train(tmp_path, 0.0)
    assert main(["eval", "actions", f"checkpoint={ckpt}", f"out_dir={tmp_path / 'ea'}"]) != 0
    err = capsys.readouterr().err
    assert "held out no episodes" in err and "val_fraction" in err


def test_a_controller_with_raw_views_is_scored_on_the_raw_store_of_its_training(tmp_path: Path) -> None:
    make_controller_store(tmp_path / "drawn" / "controller", episodes=3, seed=0)
    make_controller_store(tmp_path / "targets" / "controller_rgb", episodes=3, seed=1)
    cfg = TrainControllerConfig(data=str(tmp_path / "drawn"), raw_data=str(tmp_path / "targets"),
                                out_dir=str(tmp_path / "ckpt"), val_fraction=0.34,
                                controller=tiny_controller_config("act"),
                                trainer=TrainerConfig(accelerator="cpu", devices="1", max_steps=2, batch_size=4,
                                                      checkpoint_every_n_steps=2, val_every_n_steps=4,
                                                      tracking=TrackingConfig(wandb="disabled", local="none")))
    cfg.controller.views, cfg.controller.raw_views = ["front", "right_shoulder", "left_shoulder"], ["wrist"]
    assert run(cfg) == 0
    assert main(["eval", "actions", f"checkpoint={tmp_path / 'ckpt'}", f"out_dir={tmp_path / 'ea'}"]) == 0
    result = json.loads((tmp_path / "ea" / "action_error.json").read_text())
    from genima.data.store import EpisodeStore

    drawn, raw = EpisodeStore(tmp_path / "drawn" / "controller"), EpisodeStore(tmp_path / "targets" / "controller_rgb")
    _, [held_out] = split_episodes(drawn.keys(), 0.34, 0)
    (meta, views), (_, observed) = drawn.read(held_out), raw.read(held_out)
    controller = Controller.load(tmp_path / "ckpt")
    first = [np.abs(controller.predict(views["views"][t], views["joint_positions"][t],
                                       float(views["gripper_open"][t]), meta["goal"],
                                       observation=observed["views"][t])[0, :7] - views["actions"][t, :7]).mean()
             for t in range(10)]
    assert result["joint_error_rad"]["first_action_mean"] == pytest.approx(np.mean(first), rel=1e-6)
