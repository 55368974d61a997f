"""The controller LightningModule's optimiser and learning-rate schedule."""

from __future__ import annotations

import itertools

import lightning as L
import numpy as np
import pytest

from genima.constants import ACTION_DIM, NUM_JOINTS, VIEW_ORDER
from genima.control.module import ControllerModule

from .helpers import tiny_controller_config


def _stats() -> dict[str, np.ndarray]:
    z7, o7, z8, o8 = np.zeros(NUM_JOINTS), np.ones(NUM_JOINTS), np.zeros(ACTION_DIM), np.ones(ACTION_DIM)
    return {"action_mean": z8, "action_std": o8, "action_min": -o8, "action_max": o8,
            "state_mean": z7, "state_std": o7, "state_min": -o7, "state_max": o7}


def _lrs(schedule: str, warmup: int, max_steps: int) -> list[float]:
    cfg = tiny_controller_config("act")
    cfg.optim.lr, cfg.optim.backbone_lr = 1e-3, 5e-4
    cfg.optim.lr_schedule, cfg.optim.warmup_steps = schedule, warmup
    module = ControllerModule(cfg, _stats(), 32, len(VIEW_ORDER), 32)
    module.trainer = L.Trainer(max_steps=max_steps, accelerator="cpu", logger=False, enable_checkpointing=False)
    out = module.configure_optimizers()
    opt, sched = out["optimizer"], out["lr_scheduler"]["scheduler"]
    lrs = []
    for _ in range(max_steps):
        lrs.append(opt.param_groups[1]["lr"])  # the non-trunk group (optim.lr)
        opt.step()
        sched.step()
    return lrs


def test_cosine_schedule_warms_up_then_decays_towards_zero_over_max_steps() -> None:
    lrs = _lrs("cosine", warmup=5, max_steps=50)
    assert lrs[0] == 0.0 and lrs[5] == pytest.approx(1e-3)
    assert all(a >= b for a, b in itertools.pairwise(lrs[5:]))  # monotone after warm-up
    assert lrs[-1] < 0.01 * 1e-3


def test_constant_schedule_keeps_the_learning_rate() -> None:
    lrs = _lrs("constant", warmup=0, max_steps=10)
    assert lrs == [pytest.approx(1e-3)] * 10
