"""End-to-end: `genima train controller` on tiny stores the tests write, then Controller.load/predict."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from genima.cli import main
from genima.control.config import TrainControllerConfig
from genima.control.normalize import compute_stats
from genima.control.policy import Controller
from genima.control.train import run
from genima.data.store import EpisodeStore
from genima.training import TrainerConfig
from genima.training.config import TrackingConfig

from .helpers import make_controller_store, tiny_controller_config


def _trainer(steps: int, **kw) -> TrainerConfig:
    return TrainerConfig(accelerator="cpu", devices="1", max_steps=steps, batch_size=10, log_every_n_steps=5,
                         checkpoint_every_n_steps=steps, val_every_n_steps=steps,
                         tracking=TrackingConfig(wandb="disabled", local="csv"), **kw)


def _windows(store, key, K):
    from genima.data.windows import action_chunk

    _, a = store.read(key)
    return a, [action_chunk(a["actions"], t, K) for t in range(len(a["actions"]))]


@pytest.mark.slow
def test_act_overfits_a_tiny_dataset_and_the_checkpoint_round_trips(tmp_path):
    store = make_controller_store(tmp_path / "targets" / "controller", episodes=1)
    ctl = tiny_controller_config("act")
    ctl.augment.enabled = False
    ctl.act.dropout = ctl.act.proprio_dropout = 0.0
    ctl.optim.lr = ctl.optim.backbone_lr = 3e-3
    cfg = TrainControllerConfig(data=str(tmp_path / "targets"), out_dir=str(tmp_path / "ckpt"), val_fraction=0.0,
                                controller=ctl, trainer=_trainer(150))
    assert run(cfg) == 0
    metrics = json.loads((tmp_path / "ckpt" / "metrics.json").read_text())
    assert metrics["step"] == 150
    assert metrics["train/l1"] < 0.05, metrics  # z-scored joints: near zero

    controller = Controller.load(tmp_path / "ckpt")
    key = store.keys()[0]
    arrays, windows = _windows(store, key, ctl.chunk_size)
    meta = store.read(key)[0]
    errors = []
    for t, (chunk, mask) in enumerate(windows):
        pred = controller.predict(arrays["views"][t], arrays["joint_positions"][t], arrays["gripper_open"][t],
                                  meta["goal"])
        assert pred.shape == (ctl.chunk_size, 8)
        errors.append(np.abs(pred[mask, :7] - chunk[mask, :7]).mean())
        np.testing.assert_array_equal(pred[mask, 7], chunk[mask, 7])  # gripper state right
    assert np.mean(errors) < 0.1 * compute_stats(store, [key])["action_std"][:7].mean()

    # the same checkpoint, loaded again from the file path, gives exactly the same actions
    again = Controller.load(tmp_path / "ckpt" / "checkpoints" / "last.ckpt")
    v, j, g = arrays["views"][2], arrays["joint_positions"][2], arrays["gripper_open"][2]
    np.testing.assert_array_equal(again.predict(v, j, g, meta["goal"]), controller.predict(v, j, g, meta["goal"]))
    # statistics travel in the checkpoint
    for k, expected in compute_stats(store, [key]).items():
        np.testing.assert_allclose(again.stats[k], expected, rtol=1e-6)


@pytest.mark.slow
def test_cli_trains_diffusion_policy_baseline_on_rgb_and_resumes(tmp_path):
    """controller.inputs=rgb reads OUT/controller_rgb (the paper's Diffusion Policy baseline)."""
    make_controller_store(tmp_path / "targets" / "controller_rgb", episodes=2, size=32)
    out = tmp_path / "dp"
    args = ["train", "controller", f"data={tmp_path / 'targets'}", f"out_dir={out}", "controller.inputs=rgb",
            "controller.backend=diffusion-policy", "controller.chunk_size=4", "controller.vision.width=8",
            "controller.language.dim=16", "controller.diffusion_policy.down_dims=[16,32]",
            "controller.diffusion_policy.train_steps=10", "controller.diffusion_policy.inference_steps=10",
            "trainer.accelerator=cpu", "trainer.max_steps=4", "trainer.batch_size=4",
            "trainer.checkpoint_every_n_steps=2", "trainer.val_every_n_steps=2", "trainer.tracking.wandb=disabled"]
    assert main(args) == 0
    assert json.loads((out / "metrics.json").read_text())["step"] == 4
    assert main([*args[:-4], "trainer.max_steps=6", *args[-3:]]) == 0  # resumes from last.ckpt
    assert json.loads((out / "metrics.json").read_text())["step"] == 6
    c = Controller.load(out)
    assert (c.backend, c.inputs, c.chunk_size, c.view_size) == ("diffusion-policy", "rgb", 4, 32)
    pred = c.predict(np.zeros((4, 32, 32, 3), np.uint8), np.zeros(7), 1.0, "open the top drawer")
    assert pred.shape == (4, 8) and np.isfinite(pred).all() and set(np.unique(pred[:, 7])) <= {0.0, 1.0}


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["act", "diffusion-policy"])
def test_same_seed_same_weights_and_a_resumed_run_equals_an_uninterrupted_one(tmp_path, backend):
    """Bit for bit on CPU, with augmentation on and validation at every checkpoint (a Diffusion Policy
    validation loss draws noise)."""
    from safetensors.torch import load_file

    make_controller_store(tmp_path / "targets" / "controller", episodes=3, steps=8, size=32)

    def train(out: str, steps: int) -> dict:
        cfg = TrainControllerConfig(data=str(tmp_path / "targets"), out_dir=str(tmp_path / out), val_fraction=0.34,
                                    controller=tiny_controller_config(backend), trainer=_trainer(steps, seed=5))
        cfg.trainer.batch_size = 4
        cfg.trainer.checkpoint_every_n_steps = cfg.trainer.val_every_n_steps = 3
        assert run(cfg) == 0
        return load_file(tmp_path / out / "checkpoints" / "last" / "model.safetensors")

    def same(a: dict, b: dict) -> bool:
        return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)

    assert same(train("first", 3), train("second", 3))
    straight = train("straight", 9)
    train("resumed", 6)
    assert same(train("resumed", 9), straight)


def test_a_longer_run_on_other_data_starts_afresh_instead_of_resuming(tmp_path):
    """The same config and data path, but the data redrawn (other metadata): the checkpoints of the first data
    are moved aside and the controller trains from step 0 on the new data; on the same data it resumes."""
    data = tmp_path / "targets"

    def train(steps: int) -> int:
        cfg = TrainControllerConfig(data=str(data), out_dir=str(tmp_path / "ckpt"), val_fraction=0.0,
                                    controller=tiny_controller_config("act"), trainer=_trainer(steps))
        cfg.trainer.batch_size, cfg.trainer.val_every_n_steps = 4, 100  # only the step budget changes
        assert run(cfg) == 0
        return len(list((tmp_path / "ckpt" / "logs").glob("version_*")))

    store = make_controller_store(data / "controller", episodes=1, steps=6)
    assert train(2) == 1
    assert train(3) == 2  # the same data: resumed from step 2, a second log version beside the first
    store.update_extra(drawn={"diffusion": "another checkpoint"})  # what `genima draw` records of its drawings
    train(4)
    ckpt = tmp_path / "ckpt"
    assert [p.name for p in ckpt.glob("checkpoints.stale-*")] == ["checkpoints.stale-0"]
    assert {p.name for p in (ckpt / "checkpoints.stale-0").glob("step-*.ckpt")} == {"step-000002.ckpt",
                                                                                   "step-000003.ckpt"}
    assert {p.name for p in (ckpt / "checkpoints").glob("step-*.ckpt")} == {"step-000004.ckpt"}
    assert yaml.safe_load((ckpt / "config.yaml").read_text())["data_identity"] == EpisodeStore(store.root).identity()


def test_missing_input_store_names_the_path_and_what_exists(tmp_path, capsys):
    make_controller_store(tmp_path / "targets" / "controller", episodes=1)
    code = main(["train", "controller", f"data={tmp_path / 'targets'}", f"out_dir={tmp_path / 'o'}",
                 "controller.inputs=full_context"])
    err = capsys.readouterr().err
    assert code != 0
    assert "controller_full_context" in err and "['controller']" in err
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_controller_trains_under_ddp_on_two_cpu_processes(tmp_path):
    """`strategy=ddp devices=2 accelerator=cpu` through the real CLI (Lightning re-launches it per rank)."""
    make_controller_store(tmp_path / "targets" / "controller", episodes=2, size=32)
    out = tmp_path / "ddp"
    cmd = [sys.executable, "-m", "genima", "train", "controller", f"data={tmp_path / 'targets'}", f"out_dir={out}",
           "controller.chunk_size=4", "controller.vision.width=8", "controller.act.hidden_dim=32",
           "controller.act.ff_dim=64", "controller.act.num_heads=2", "controller.act.enc_layers=1",
           "controller.act.dec_layers=1", "controller.act.vae_enc_layers=1", "controller.language.dim=16",
           "trainer.accelerator=cpu", "trainer.devices=2", "trainer.strategy=ddp", "trainer.max_steps=3",
           "trainer.batch_size=2", "trainer.checkpoint_every_n_steps=3", "trainer.tracking.wandb=disabled"]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=400, env=env, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    c = Controller.load(out)
    pred = c.predict(np.zeros((4, 32, 32, 3), np.uint8), np.zeros(7), 0.0, "open the top drawer")
    assert pred.shape == (4, 8)
    assert Path(out / "checkpoints" / "step-000003.ckpt").is_file()
