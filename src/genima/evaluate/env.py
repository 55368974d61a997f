"""The simulated task as the episode runner sees it: :class:`~genima.sim.env.PandaEnv` behind ``EvalEnv``.

Converts the env's observation dict into an :class:`~genima.agents.base.Observation` and keeps the time
spent in physics (``sim``: physics steps, forward kinematics) apart from camera rendering (``obs_render``).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from genima.agents.base import Observation
from genima.constants import CONTROL_HZ
from genima.sim.config import SimConfig


class SimEvalEnv:
    """One task's env; ``reset(seed)`` / ``step(action)`` return Observations, ``success()`` the task's check."""

    fps = CONTROL_HZ

    def __init__(self, task: str, sim: SimConfig, perturb: list[str] | None = None):
        from dataclasses import replace

        from genima.sim.env import PandaEnv

        self.task = task
        self.env = PandaEnv(task, replace(sim, perturb=list(perturb if perturb is not None else sim.perturb)))
        self.max_steps = self.env.max_steps
        self.timings: dict[str, float] = {}
        self._success = False
        rig = self.env.rig
        if rig is not None:  # time camera rendering apart from physics
            render = rig.render

            def timed_render(data: Any) -> np.ndarray:
                start = time.perf_counter()
                try:
                    return render(data)
                finally:
                    self.timings["obs_render"] = self.timings.get("obs_render", 0.0) + time.perf_counter() - start

            rig.render = timed_render

    @property
    def failure_reason(self) -> str | None:
        return self.env.failure_reason

    def _observation(self, obs: dict[str, Any]) -> Observation:
        cams = obs["cameras"]
        return Observation(views=obs["rgb"], joint_positions=np.asarray(obs["joint_positions"]),
                           gripper_open=int(obs["gripper_open"]), goal=str(obs["goal"]), task=self.task,
                           step=int(obs["step"]), intrinsics=np.stack([c.K for c in cams]),
                           extrinsics=np.stack([c.T_world_from_camera for c in cams]))

    def _timed(self, fn: Any, *args: Any, **kwargs: Any) -> Any:
        before = self.timings.get("obs_render", 0.0)
        start = time.perf_counter()
        out = fn(*args, **kwargs)
        rendered = self.timings.get("obs_render", 0.0) - before
        self.timings["sim"] = self.timings.get("sim", 0.0) + time.perf_counter() - start - rendered
        return out

    def reset(self, seed: int) -> Observation:
        self.timings = {}
        obs, _ = self._timed(self.env.reset, seed=int(seed))
        self._success = bool(self.env.success())
        return self._observation(obs)

    def step(self, action: np.ndarray) -> Observation:
        obs, _, _, _, info = self._timed(self.env.step, action)
        self._success = bool(info["success"])
        return self._observation(obs)

    def success(self) -> bool:
        return self._success

    def close(self) -> None:
        self.env.close()


def make_eval_env(task: str, sim: SimConfig, perturb: list[str] | None = None) -> SimEvalEnv:
    return SimEvalEnv(task, sim, perturb)
