"""Normalisation of joint states and actions, computed once from the training data and kept in the checkpoint.

ACT (paper appendix table: "zero mean, unit variance"): joint positions of the state and of the actions are
z-scored; the gripper stays 0/1 (it is trained with binary cross-entropy). Diffusion Policy (appendix table:
"[-1, 1]"): every action dimension, gripper included, is scaled from its [min, max] to [-1, 1]; the state
joints likewise. The statistics are buffers of :class:`Normalizer`, so they travel in the state dict of the
model and survive save/load with it.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import torch
from torch import nn

from genima.constants import ACTION_DIM, NUM_JOINTS
from genima.data.schema import EpisodeKey, SchemaError
from genima.data.store import EpisodeStore

#: ACT clamps the standard deviation at 1e-2 so that a joint that barely moves in the data is not blown up.
MIN_STD = 1e-2
#: A dimension whose range is below this is mapped as if its range were 2 (centred at its value).
MIN_RANGE = 1e-4
STAT_NAMES = ("action_mean", "action_std", "action_min", "action_max",
              "state_mean", "state_std", "state_min", "state_max")


def compute_stats(store: EpisodeStore, keys: Iterable[EpisodeKey], action_mode: str = "absolute"
                  ) -> dict[str, np.ndarray]:
    """Per-dimension mean/std/min/max of ``actions`` (8, in ``action_mode``: each episode's actions as one chunk
    from its first joints, :func:`genima.control.action_modes.encode`) and ``joint_positions`` (7) over every
    step."""
    from genima.control.action_modes import encode

    actions, states = [], []
    for key in keys:
        with store.open(key) as r:
            a, s = r["actions"][()], r["joint_positions"][()]
        if a.ndim != 2 or a.shape[1] != ACTION_DIM:
            raise SchemaError(f"{store.root}: episode {key}: 'actions' has shape {a.shape}, expected (T, {ACTION_DIM})")
        if s.ndim != 2 or s.shape[1] != NUM_JOINTS:
            raise SchemaError(f"{store.root}: episode {key}: 'joint_positions' has shape {s.shape}, "
                              f"expected (T, {NUM_JOINTS})")
        actions.append(encode(a, s[0], action_mode))
        states.append(s)
    if not actions:
        raise SchemaError(f"{store.root}: no episodes to compute normalisation statistics from")
    a = np.concatenate(actions).astype(np.float64)
    s = np.concatenate(states).astype(np.float64)
    if not (np.isfinite(a).all() and np.isfinite(s).all()):
        raise SchemaError(f"{store.root}: actions or joint positions contain NaN/inf")
    return {"action_mean": a.mean(0), "action_std": a.std(0), "action_min": a.min(0), "action_max": a.max(0),
            "state_mean": s.mean(0), "state_std": s.std(0), "state_min": s.min(0), "state_max": s.max(0)}


class Normalizer(nn.Module):
    """``mode='zscore'`` (ACT: joints z-scored, gripper untouched) or ``'minmax'`` (Diffusion Policy: all to
    [-1, 1]). ``state()``/``action()`` normalise, ``unaction()`` inverts ``action()``."""

    def __init__(self, stats: dict[str, np.ndarray], mode: str):
        super().__init__()
        if mode not in ("zscore", "minmax"):
            raise ValueError(f"unknown normalisation mode {mode!r}")
        self.mode = mode
        for name in STAT_NAMES:
            self.register_buffer(name, torch.as_tensor(np.asarray(stats[name]), dtype=torch.float32).clone())

    def stats(self) -> dict[str, np.ndarray]:
        return {name: getattr(self, name).detach().cpu().numpy().astype(np.float64) for name in STAT_NAMES}

    @staticmethod
    def _minmax(lo: torch.Tensor, hi: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Centre and half-range of [lo, hi]; near-constant dimensions get half-range 1."""
        half = (hi - lo) / 2
        return (hi + lo) / 2, torch.where(half < MIN_RANGE / 2, torch.ones_like(half), half)

    def state(self, joints: torch.Tensor) -> torch.Tensor:
        """Normalised joint positions (..., 7)."""
        if self.mode == "zscore":
            return (joints - self.state_mean) / self.state_std.clamp_min(MIN_STD)
        centre, half = self._minmax(self.state_min, self.state_max)
        return (joints - centre) / half

    def action(self, actions: torch.Tensor) -> torch.Tensor:
        """Normalised actions (..., 8)."""
        if self.mode == "zscore":
            joints = (actions[..., :NUM_JOINTS] - self.action_mean[:NUM_JOINTS]) / \
                self.action_std[:NUM_JOINTS].clamp_min(MIN_STD)
            return torch.cat([joints, actions[..., NUM_JOINTS:]], dim=-1)
        centre, half = self._minmax(self.action_min, self.action_max)
        return (actions - centre) / half

    def unaction(self, normalised: torch.Tensor) -> torch.Tensor:
        """Inverse of :meth:`action` (..., 8)."""
        if self.mode == "zscore":
            joints = normalised[..., :NUM_JOINTS] * self.action_std[:NUM_JOINTS].clamp_min(MIN_STD) + \
                self.action_mean[:NUM_JOINTS]
            return torch.cat([joints, normalised[..., NUM_JOINTS:]], dim=-1)
        centre, half = self._minmax(self.action_min, self.action_max)
        return normalised * half + centre
